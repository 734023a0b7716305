# Issue 31: the pre-tanh residual (residual: 0.3, residual_space: pre-tanh) at the paper's 400,000
# env steps on retreat, where the frozen decoder bounds SAC-CVAE short of SAC: along SAC's episodes
# its Alice x-move lies outside the decoder's reach in a third of the slots (benchmarks/README.md,
# "What bounds it short of SAC"), and the residual reaches past it. At 40,000 env steps it was level
# with the defaults (update-residual-pre-tanh.yaml). Training seeds 0-4, as claims.yaml's 400,000-
# step runs; judged on the validation curves (seeds 2000-2009, in each run's metrics.jsonl) against
# those runs' (experiments/records/claims/), and its closing evaluation on the screening seeds
# 3000-3009, never the test seeds. About 40 minutes a run on a 2-core machine. Seed 4 was stopped,
# and approach not run, for the screens of a larger residual (benchmarks/README.md, "A residual
# that reaches the jammers' best power").
#   marjam experiment experiments/screening/update-residual-pre-tanh-400k.yaml
name: update-residual-pre-tanh-400k
algo_config: {sac-cvae: {residual: 0.3, residual_space: pre-tanh}}
scenarios: [retreat]
algorithms: [sac-cvae]
budgets: [400000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
