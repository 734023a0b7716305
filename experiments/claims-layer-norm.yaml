# Issue 31: claims.yaml's SAC-CVAE runs with layer-normalised critics (critic_layer_norm: true),
# the better default by the screens on the screening seeds at 40,000 env steps: above today's
# defaults on extended, level with them on approach and retreat
# (experiments/screening/{extended,approach,retreat}-layer-norm.yaml; benchmarks/README.md,
# "Layer-normalised critics on today's defaults"). The same grid points, seeds and settings as
# claims.yaml's SAC-CVAE runs, so these are the runs of the next defaults; the report sets each
# beside the defaults' under a name of its own until the default moves. The choice was made on the
# screening seeds and the validation curves (metrics.jsonl), never on these runs' test-seed
# evaluations. Extended's 120,000-step runs first, where the goal against the heuristic misses,
# then random_walk's, then the short runs, and the 400,000-step runs (about 50 min each) last, so
# that a session's end loses as little training as it can. Its
# finished runs are kept in experiments/records/claims-layer-norm/ (`python experiments/records.py
# restore claims-layer-norm` to resume).
#   marjam experiment experiments/claims-layer-norm.yaml && marjam report results/claims results/claims-layer-norm
name: claims-layer-norm
algo_config: {sac-cvae: {critic_layer_norm: true}}
scenarios: [extended]
algorithms: [sac-cvae]
budgets: [120000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10}
grids:
  - {}
  - {scenarios: [random_walk], budgets: [120000]}
  - {scenarios: [approach, retreat, extended, random_walk], budgets: [40000]}
  - {scenarios: [approach, retreat, extended, random_walk], budgets: [40000], jamming: [false]}   # the non-jamming approach
  - {scenarios: [approach, retreat], budgets: [400000]}
