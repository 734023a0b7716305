# Issue 31's screen on extended, the baseline: SAC-CVAE at today's defaults, 5 training seeds at
# 40,000 env steps, judged on the screening seeds 3000-3009 (test_seed) and the validation seeds,
# never the test seeds. (coordination-sac-cvae.yaml ran seed 0 at the defaults of its day.)
#   marjam experiment experiments/screening/extended-sac-cvae.yaml
name: extended-sac-cvae
scenarios: [extended]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
algo_config: {sac-cvae: {residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927
