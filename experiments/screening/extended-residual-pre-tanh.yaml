# Issue 31's screen on extended: a pre-tanh residual large enough to reach the jammers' best power.
# The frozen decoder's lowest jammer power averages p = -0.81 to -0.90 (0.2-0.39 mW) while the best
# is 0.02 mW (p = -0.99); tanh(u + phi r) reaches it from u = atanh(-0.844) at phi r = -1.41, so
# residual: 1.5 (benchmarks/README.md, "On extended: the jammers' power"). Beside
# extended-sac-cvae.yaml (the defaults): 5 training seeds at 40,000 env steps, judged on the
# screening seeds 3000-3009 (test_seed) and the validation seeds, never the test seeds.
#   marjam experiment experiments/screening/extended-residual-pre-tanh.yaml
name: extended-residual-pre-tanh
algo_config: {sac-cvae: {residual: 1.5, residual_space: pre-tanh}}
scenarios: [extended]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
