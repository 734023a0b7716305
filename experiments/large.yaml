# Issue 32: the larger multi-UAV scenarios (5 and 10 jammers against as many Eves) in the results:
# the floors, then the learner that coordinates on extended (SAC + LSTM with layer-normalised
# critics, experiments/coordination-normalised.yaml) at the same budget, 5 training seeds, on the
# test seeds 1000-1009.  Planners first, so that a short sitting finishes them.
#   python experiments/records.py restore large && marjam experiment experiments/large.yaml
name: large
scenarios: [extended_5x5, extended_10x10]
seeds: [0, 1, 2, 3, 4]
grids:
  - {algorithms: [heuristic, hover, random, greedy]}
  - {algorithms: [sac], budgets: [120000], predictor: [true]}
algo_config: {sac: {critic_layer_norm: true}}
