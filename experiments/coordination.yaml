# Issue 32: learners that coordinate three jammers against three Eves, at equal budgets.
# SAC with the LSTM predictor (SAC + LSTM: each Eve's estimated position in every input, in place
# of its masked history), chosen by the screen on the screening seeds 3000-3009
# (experiments/screening/coordination*.yaml; benchmarks/README.md, "Learners that coordinate"),
# at the budget of the results' SAC on extended (120,000 env steps), 5 training seeds, evaluated
# on the test seeds 1000-1009 once, at the end.
#   python experiments/records.py restore coordination && marjam experiment experiments/coordination.yaml
name: coordination
scenarios: [extended]
algorithms: [sac]
budgets: [120000]
seeds: [0, 1, 2, 3, 4]
predictor: [true]
