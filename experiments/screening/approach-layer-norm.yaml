# Issue 31: layer-normalised critics on today's SAC-CVAE defaults, on approach, the screen a default
# must pass beside extended's (extended-layer-norm.yaml, above the defaults there). Same seeds,
# budget and protocol as residual-pre-tanh-mid.yaml's approach runs, its control: judged on the
# screening seeds 3000-3009, never the test seeds.
#   marjam experiment experiments/screening/approach-layer-norm.yaml
name: approach-layer-norm
algo_config: {sac-cvae: {critic_layer_norm: true}}
scenarios: [approach]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
