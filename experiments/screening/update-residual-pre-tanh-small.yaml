# Issue 31's residual screen after its failure was found: the bounded residual actor (residual:
# 0.1) added inside the decoder's tanh (residual_space: pre-tanh) instead of to the decoded action.
# Total reward falls off a cliff at a jammer's power 0 (p = -1) right beside its best power, and a
# residual in action units clipped the jammer silent in every run of update-residual.yaml and
# update-residual-small.yaml (benchmarks/README.md, "The residual actor on today's defaults").
# Same seeds, budget and protocol: judged on the screening seeds 3000-3009.
#   marjam experiment experiments/screening/update-residual-pre-tanh-small.yaml
name: update-residual-pre-tanh-small
algo_config: {sac-cvae: {residual: 0.1, residual_space: pre-tanh}}
scenarios: [approach, retreat]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
