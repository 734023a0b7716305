# The budget scenario (a power budget that binds; docs/training.md, "Pacing a budget that binds") at
# today's SAC-CVAE defaults (gamma 0.97 where the budget binds) rather than budget.yaml's paper
# preset: issue 31's check that a 50,000-env-step run with the defaults ends above hover by the
# rule, with fewer than 5 MU-rate-violation slots per episode.  budget.yaml's planners (hover,
# random, greedy, heuristic) are the same episodes, so they are not run again.  The same run at
# gamma 0.9, the default before, is budget-defaults-gamma-0.9.yaml.  Its finished runs are kept in
# experiments/records/budget-defaults/.
#   marjam experiment experiments/budget-defaults.yaml && marjam report results/budget-defaults
name: budget-defaults
scenarios: [budget]
algorithms: [sac-cvae]
train: {envs: 8, eval_every: 2000, eval_episodes: 10}
budgets: [50000]
seeds: [0]
