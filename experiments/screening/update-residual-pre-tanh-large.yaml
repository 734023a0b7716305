# Issue 31's residual screen, the residual of extended-residual-pre-tanh.yaml on approach: residual
# 1.5 inside the decoder's tanh (residual_space: pre-tanh), large enough to reach any power from
# the frozen decoder's. Same seeds, budget and protocol as update-residual-pre-tanh.yaml
# (0.3) and -small.yaml (0.1), beside the defaults (update-frozen-early.yaml's records): judged on
# the screening seeds 3000-3009. Approach only: below the defaults there by the rule (benchmarks/
# README.md), it cannot be the default whatever retreat says, so retreat was not run.
#   marjam experiment experiments/screening/update-residual-pre-tanh-large.yaml
name: update-residual-pre-tanh-large
algo_config: {sac-cvae: {residual: 1.5, residual_space: pre-tanh}}
scenarios: [approach]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
