# Issue 32's screen: what lets SAC coordinate three jammers against three Eves on extended.
# The actor layouts, per-agent (today's default) against shared-jammers (one network for every
# jammer, its index an input), 3 training seeds at 40,000 env steps, judged on the screening
# seeds 3000-3009 (test_seed) and the validation seeds, never the test seeds.
#   marjam experiment experiments/screening/coordination-layer-norm.yaml
# The grid of coordination-layouts.yaml with layer-normalised critics (critic_layer_norm).
name: coordination-layer-norm
scenarios: [extended]
algorithms: [sac]
budgets: [40000]
seeds: [0, 1, 2]
actors: [per-agent, shared-jammers]
train: {eval_episodes: 10, test_seed: 3000}
algo_config: {sac: {critic_layer_norm: true}}
