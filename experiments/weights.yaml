# The weight study of the paper's Fig. 10 and the Pareto fronts (issue 31): SAC-CVAE, SAC and greedy
# on approach at w1 = 0.4 and 0.8 (w2 = 1 - w1), beside claims.yaml's runs at the scenario's own
# 0.6 / 0.4; the claims budget (40,000 env steps), 3 seeds, the test seeds 1000-1009.  Its finished
# runs are kept in experiments/records/weights/ (`python experiments/records.py restore weights`).
#   marjam experiment experiments/weights.yaml && marjam report results/claims results/weights
name: weights
scenarios: [approach]
algorithms: [sac-cvae, sac, greedy]
weights: [[0.4, 0.6], [0.8, 0.2]]
budgets: [40000]
seeds: [0, 1, 2]
train: {eval_episodes: 10}
