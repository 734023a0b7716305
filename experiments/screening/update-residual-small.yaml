# Issue 31's second residual screen: today's defaults with a smaller residual range (residual: 0.1).
# At 0.3 the residual actor learned slower from the first evaluations and ended below the defaults
# by the rule on approach and retreat (update-residual.yaml; benchmarks/README.md, "The residual
# actor on today's defaults"). The frozen decoder misses SAC's Alice x-move in a third of the slots
# on retreat, by 0.154 averaged over all slots ("What bounds it short of SAC"): a range of 0.1
# reaches part of that with a third of 0.3's perturbation. Same seeds, budget and protocol: judged
# on the screening seeds 3000-3009.
#   marjam experiment experiments/screening/update-residual-small.yaml
name: update-residual-small
algo_config: {sac-cvae: {residual: 0.1, residual_space: action}}  # as it ran: in action units, the default through eeaa927
scenarios: [approach, retreat]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
