# Issue 32: coordination.yaml's SAC + LSTM with layer-normalised critics (critic_layer_norm), chosen
# by the screen on the screening seeds 3000-3009 (experiments/screening/coordination-lstm-layer-norm.yaml;
# benchmarks/README.md, "Learners that coordinate"), at the same budget (120,000 env steps),
# 5 training seeds, evaluated on the test seeds 1000-1009 once, at the end.
#   python experiments/records.py restore coordination-normalised && marjam experiment experiments/coordination-normalised.yaml
name: coordination-normalised
scenarios: [extended]
algorithms: [sac]
budgets: [120000]
seeds: [0, 1, 2, 3, 4]
predictor: [true]
algo_config: {sac: {critic_layer_norm: true}}
