# Issue 31: what holds today's SAC-CVAE level with the heuristic on extended? SAC + LSTM rose from
# level to 37% above it with layer-normalised critics (coordination-normalised.yaml); SAC-CVAE has
# the LSTM already. At the update of 27b71ef the norm did not help it on one seed
# (coordination-sac-cvae-layer-norm.yaml, 8.4 against 15.9); this screens it on today's defaults
# (the residual 0.7 inside the decoder's tanh). Same seeds, budget and protocol as
# residual-pre-tanh-mid.yaml's extended runs, its control: judged on the screening seeds
# 3000-3009, never the test seeds.
#   marjam experiment experiments/screening/extended-layer-norm.yaml
name: extended-layer-norm
algo_config: {sac-cvae: {critic_layer_norm: true}}
scenarios: [extended]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
