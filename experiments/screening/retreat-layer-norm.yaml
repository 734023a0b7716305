# Issue 31: layer-normalised critics on today's SAC-CVAE defaults, on retreat, the last screen a
# default must pass beside extended's (extended-layer-norm.yaml, above the defaults there) and
# approach's (approach-layer-norm.yaml, level with them). Same seeds, budget and protocol as
# residual-pre-tanh-mid.yaml's retreat runs, its control: judged on the screening seeds
# 3000-3009, never the test seeds.
#   marjam experiment experiments/screening/retreat-layer-norm.yaml
name: retreat-layer-norm
algo_config: {sac-cvae: {critic_layer_norm: true}}
scenarios: [retreat]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
