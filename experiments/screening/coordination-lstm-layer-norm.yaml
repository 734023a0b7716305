# Issue 32's screen, on SAC + LSTM (coordination-lstm.yaml's per-agent runs): with layer-normalised
# critics (critic_layer_norm).  40,000 env steps, judged on the screening seeds 3000-3009
# (test_seed) and the validation seeds, never the test seeds.
#   marjam experiment experiments/screening/coordination-lstm-layer-norm.yaml
name: coordination-lstm-layer-norm
scenarios: [extended]
algorithms: [sac]
budgets: [40000]
seeds: [0]
predictor: [true]
train: {eval_episodes: 10, test_seed: 3000}
algo_config: {sac: {critic_layer_norm: true}}
