# Issue 31's screen, the baseline: SAC-CVAE with its update as it was at 27b71ef (today's defaults,
# each field added since at its legacy value), 5 training seeds on approach and retreat at the
# claims budget, judged on the screening seeds 3000-3009 (test_seed) and the validation seeds,
# never the test seeds.
#   marjam experiment experiments/screening/update-27b71ef.yaml
name: update-27b71ef
scenarios: [approach, retreat]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
algo_config: {sac-cvae: {residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927
