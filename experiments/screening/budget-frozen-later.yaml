# Issue 31: on the `budget` scenario (one update per env step, 8 copies) the defaults freeze the
# CVAE after 475 updates, at env step 2,475, where the fast pace freezes it at 5,800.  This screen
# freezes it at env step 5,800 there too (experiments/configs/sac-cvae-frozen-at-5800.yaml), beside
# budget-defaults.yaml's run at the defaults; judged on the validation curves and the screening
# seeds 3000-3009, never the test seeds.
#   marjam experiment experiments/screening/budget-frozen-later.yaml
name: budget-frozen-later
config: experiments/configs/sac-cvae-frozen-at-5800.yaml
scenarios: [budget]
algorithms: [sac-cvae]
budgets: [50000]
seeds: [0]
train: {envs: 8, eval_every: 2000, eval_episodes: 10, test_seed: 3000}
# the discount it ran at, the paper's 0.9: SAC-CVAE's default where the budget binds was 0.9 then (0.97 now)
algo_config: {sac-cvae: {gamma: 0.9, residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927
