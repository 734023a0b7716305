# Issue 31: on the `budget` scenario today's SAC-CVAE defaults end below hover, their actor
# spending early (MU-rate violations late in the episode), where the update of 27b71ef, whose
# policy was its CVAE decoder's advantage-conditioned copy of the buffer, paced it.  An actor that
# follows Q's gradient weighs a penalty 20 slots ahead at 0.9^20 = 0.12 of one now; this screen
# keeps today's defaults with the discount that sees further, gamma 0.97 (docs/training.md,
# "Pacing a budget that binds"); judged on the validation curves and the screening seeds
# 3000-3009, never the test seeds.
#   marjam experiment experiments/screening/budget-gamma-0.97.yaml
name: budget-gamma-0.97
scenarios: [budget]
algorithms: [sac-cvae]
gammas: [0.97]
budgets: [50000]
seeds: [0, 1, 2]
train: {envs: 8, eval_every: 2000, eval_episodes: 10, test_seed: 3000}
algo_config: {sac-cvae: {residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927
