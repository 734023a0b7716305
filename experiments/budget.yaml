# Pacing a power budget that binds (the `budget` scenario: approach with P_max 20 mW, so the
# 400 mW budget runs out after 20 full-power slots).  Which levers help SAC-CVAE pace its power:
# a longer-sighted discount (gammas) and each UAV's fair share of its budget as an input
# (budget_share).  The screen runs every combination once at 20,000 env steps; the winner is
# confirmed at 50,000 env steps on 3 seeds with the project's defaults (gammas and budget_share
# left null: the fair share on, gamma 0.9), beside hover, random, greedy and the heuristic.
# docs/training.md, "Pacing a budget that binds", has the tables.
#   marjam experiment experiments/budget.yaml && marjam report results/budget
# Trained before the fast defaults (issue 14): `preset: paper` keeps these runs' settings.
name: budget
preset: paper
scenarios: [budget]
algorithms: [sac-cvae]
train: {envs: 8, eval_every: 2000, eval_episodes: 10}
grids:
  - {budgets: [20000], seeds: [0], gammas: [0.9, 0.97, 0.99], budget_share: [false, true]}   # the screen
  - {budgets: [50000], seeds: [0, 1, 2]}                                # the defaults, confirmed
  - {algorithms: [hover, random, greedy, heuristic]}
