# Issue 31: on the `budget` scenario today's SAC-CVAE defaults end below hover, and moving the
# CVAE's freeze (budget-frozen-later.yaml, budget-never-frozen.yaml) did not bring them above it.
# This screen keeps today's defaults but puts back one other setting the update of 27b71ef had:
# lambda = 2.5 / mean |Q| on the soft critics, not 1 (experiments/configs/sac-cvae-lambda-normalised.yaml); judged on the validation curves and the
# screening seeds 3000-3009, never the test seeds.
#   marjam experiment experiments/screening/budget-lambda-normalised.yaml
name: budget-lambda-normalised
config: experiments/configs/sac-cvae-lambda-normalised.yaml
scenarios: [budget]
algorithms: [sac-cvae]
budgets: [50000]
seeds: [0]
train: {envs: 8, eval_every: 2000, eval_episodes: 10, test_seed: 3000}
# the discount it ran at, the paper's 0.9: SAC-CVAE's default where the budget binds was 0.9 then (0.97 now)
algo_config: {sac-cvae: {gamma: 0.9, residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927
