# Issue 31: claims.yaml's SAC-CVAE runs with the pre-tanh residual at 0.7 (residual: 0.7,
# residual_space: pre-tanh), the better default by the screens: level with the defaults on
# approach and retreat at 40,000 env steps, above them on extended, where it reaches the jammers'
# best power (experiments/screening/residual-pre-tanh-mid.yaml; benchmarks/README.md, "A residual
# that reaches the jammers' best power"). The same grid points, seeds and settings as claims.yaml's
# SAC-CVAE runs, so these are the runs of the new defaults; the report sets each beside the
# defaults' under a name of its own until the default moves. The choice was made on the
# screening seeds and the validation curves (metrics.jsonl), never on these runs' test-seed
# evaluations. Extended's 120,000-step runs first, where the gap to the heuristic is, then the
# 400,000-step runs, where the goal against SAC is decided. Its finished
# runs are kept in experiments/records/claims-residual/ (`python experiments/records.py restore
# claims-residual` to resume).
#   marjam experiment experiments/claims-residual.yaml && marjam report results/claims results/claims-residual
name: claims-residual
algo_config: {sac-cvae: {residual: 0.7, residual_space: pre-tanh}}
scenarios: [extended]
algorithms: [sac-cvae]
budgets: [120000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10}
grids:
  - {}
  - {scenarios: [approach, retreat], budgets: [400000]}
  - {scenarios: [approach, retreat, extended, random_walk], budgets: [40000]}
  - {scenarios: [approach, retreat, extended, random_walk], budgets: [40000], jamming: [false]}   # the non-jamming approach
