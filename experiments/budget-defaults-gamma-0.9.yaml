# budget-defaults.yaml as it was before SAC-CVAE's discount moved to 0.97 where the budget binds:
# issue 31's update at the paper's gamma 0.9, on the test seeds.  Its actor spent Alice's budget
# early and the run ended below hover (docs/training.md, "Pacing a budget that binds"); kept as
# the measurement behind that default.  Its finished run is kept in
# experiments/records/budget-defaults-gamma-0.9/.
#   marjam experiment experiments/budget-defaults-gamma-0.9.yaml
name: budget-defaults-gamma-0.9
scenarios: [budget]
algorithms: [sac-cvae]
train: {envs: 8, eval_every: 2000, eval_episodes: 10}
algo_config: {sac-cvae: {gamma: 0.9, residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927
budgets: [50000]
seeds: [0]
