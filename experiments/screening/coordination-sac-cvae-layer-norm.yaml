# Issue 32's screen, on SAC-CVAE (which has the LSTM by default) on extended: with layer-normalised
# critics (critic_layer_norm), against coordination-sac-cvae.yaml.  40,000 env steps, judged on the screening
# seeds 3000-3009 (test_seed) and the validation seeds, never the test seeds.
#   marjam experiment experiments/screening/coordination-sac-cvae-layer-norm.yaml
name: coordination-sac-cvae-layer-norm
scenarios: [extended]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0]
train: {eval_episodes: 10, test_seed: 3000}
algo_config: {sac-cvae: {critic_layer_norm: true, residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927
