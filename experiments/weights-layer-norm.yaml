# weights.yaml's SAC-CVAE runs with layer-normalised critics (critic_layer_norm: true), the better
# SAC-CVAE default by the screens (experiments/claims-layer-norm.yaml says which), run before the
# default moves so that Fig. 10 and the Pareto fronts are drawn from the defaults it would move to
# (the weight 0.6 is claims-layer-norm.yaml's).  SAC and greedy keep their weights.yaml runs.  Its
# finished runs are kept in experiments/records/weights-layer-norm/.
#   marjam experiment experiments/weights-layer-norm.yaml && marjam report results/weights results/weights-layer-norm
name: weights-layer-norm
algo_config: {sac-cvae: {critic_layer_norm: true}}
scenarios: [approach]
algorithms: [sac-cvae]
weights: [[0.4, 0.6], [0.8, 0.2]]
budgets: [40000]
seeds: [0, 1, 2]
train: {eval_episodes: 10}
