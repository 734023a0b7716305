# Smoke test of the whole results pipeline: every algorithm, the floors (hover, random) and the
# non-jamming baseline on both Eve patterns, the extended scenario, two reward weightings, the
# LSTM ablations and both actor layouts, each at a tiny budget (two seeds, so every table has an interval).  CI runs
#   marjam experiment experiments/smoke.yaml --out results/smoke && marjam report results/smoke
# and checks that every figure is drawn.  The numbers mean nothing at this budget.
name: smoke
scenarios: [approach, retreat]
algorithms: [sac-cvae, sac, ddpg, td3, ppo, greedy, heuristic, hover, random]
budgets: [256]
seeds: [0, 1]
train: {envs: 4, learning_starts: 128, eval_every: 128, eval_episodes: 2,
        predictor_episodes: 16, predictor_epochs: 2, predictor_finetune_every: 100000}
algo_config:
  ppo: {rollout_steps: 128, batch_size: 32, epochs: 2}
grids:
  - {}                                                        # the main comparison (Figs. 4-7)
  - {algorithms: [sac-cvae], jamming: [false]}                # non-jamming (Fig. 3)
  - {scenarios: [extended], algorithms: [sac-cvae], jamming: [true, false]}   # Fig. 11
  - {scenarios: [approach], algorithms: [sac-cvae, sac], weights: [[0.4, 0.6], [0.8, 0.2]]}  # Fig. 10, Pareto
  - {scenarios: [approach], algorithms: [sac-cvae], predictor: [false]}        # ablation: SAC-CVAE without the LSTM
  - {scenarios: [approach], algorithms: [sac], predictor: [true]}              # ablation: SAC + LSTM
  - {scenarios: [approach], algorithms: [sac-cvae], actors: [joint]}           # layouts
