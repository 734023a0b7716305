# Issue 31: on the `budget` scenario the defaults (CVAE frozen after 475 updates, at env step
# 2,475 at this pace) and the freeze at env step 5,800 (budget-frozen-later.yaml) both ended below
# hover; the update of 27b71ef, whose CVAE never froze here, paced the budget.  This screen keeps
# today's defaults but never freezes the CVAE within the run
# (experiments/configs/sac-cvae-never-frozen.yaml); judged on the validation curves and the
# screening seeds 3000-3009, never the test seeds.
#   marjam experiment experiments/screening/budget-never-frozen.yaml
name: budget-never-frozen
config: experiments/configs/sac-cvae-never-frozen.yaml
scenarios: [budget]
algorithms: [sac-cvae]
budgets: [50000]
seeds: [0]
train: {envs: 8, eval_every: 2000, eval_episodes: 10, test_seed: 3000}
# the discount it ran at, the paper's 0.9: SAC-CVAE's default where the budget binds was 0.9 then (0.97 now)
algo_config: {sac-cvae: {gamma: 0.9, residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927
