# budget-defaults.yaml's run with layer-normalised critics (critic_layer_norm: true), the better
# SAC-CVAE default by the screens (experiments/claims-layer-norm.yaml says which), run before the
# default moves so that issue 31's check on the budget scenario (a 50,000-env-step run with the
# defaults above hover by the rule, with fewer than 5 MU-rate-violation slots per episode) is
# measured on the defaults it would move to.  Its finished runs are kept in
# experiments/records/budget-defaults-layer-norm/.
#   marjam experiment experiments/budget-defaults-layer-norm.yaml && marjam report results/budget-defaults-layer-norm
name: budget-defaults-layer-norm
algo_config: {sac-cvae: {critic_layer_norm: true}}
scenarios: [budget]
algorithms: [sac-cvae]
train: {envs: 8, eval_every: 2000, eval_episodes: 10}
budgets: [50000]
seeds: [0]
