# Issue 32's screen, on SAC + LSTM (coordination-lstm.yaml's per-agent runs): twice the gradient
# updates per env step at half the batch (0.25 updates of batch 128: the same replay samples per
# env step as the defaults' 0.125 of 256), since on extended the updates, not the env steps, bound
# what a run reaches (benchmarks/README.md, "What bounds SAC-CVAE on extended").  40,000 env
# steps, judged on the screening seeds 3000-3009 (test_seed) and the validation seeds.
#   marjam experiment experiments/screening/coordination-lstm-pace.yaml
name: coordination-lstm-pace
scenarios: [extended]
algorithms: [sac]
budgets: [40000]
seeds: [0]
predictor: [true]
train: {eval_episodes: 10, test_seed: 3000, updates_per_step: 0.25}
algo_config: {sac: {batch_size: 128}}
