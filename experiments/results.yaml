# The run docs/RESULTS.md was generated from: experiments/paper.yaml's grids cut down to 10,000
# env steps per run (2.5% of the paper's budget), 3 seeds, the weight study at w1 = 0.4, 0.6 and
# 0.8 for SAC-CVAE and SAC: 99 runs.  87 of them fitted one sitting (4.1 hours of training and
# evaluation, run two at a time on 2 cores beside other work); their compact records are in
# experiments/records/results/ (`python experiments/records.py restore results` lays them out
# under results/results/, after which this experiment trains only the 12 runs still missing).
# The baselines run without the LSTM predictor, as the paper compares them; SAC + LSTM and
# SAC-CVAE without it are the ablation.  Hover, random and the heuristic (examples/quickstart.py's
# controller, `--policy heuristic`) are the floors in every table.
#   marjam experiment experiments/results.yaml && marjam report results/results
# Trained before the fast defaults (issue 14): `preset: paper` keeps these runs' settings (batch 128,
# one update per env step, the last policy), so the records below are these runs and the 12 missing
# ones train as they did.
name: results
preset: paper
scenarios: [approach, retreat]
algorithms: [sac-cvae, sac, ddpg, td3, ppo, greedy, heuristic, hover, random]
budgets: [10000]
seeds: [0, 1, 2]
train: {envs: 8, eval_every: 1000, eval_episodes: 10}
grids:
  - {}
  - {algorithms: [sac-cvae], jamming: [false]}
  - {scenarios: [extended], algorithms: [sac-cvae], jamming: [true, false]}
  - {scenarios: [extended], algorithms: [greedy, heuristic, hover, random]}
  - {scenarios: [approach], algorithms: [sac-cvae, sac], weights: [[0.4, 0.6], [0.8, 0.2]]}
  - {scenarios: [approach], algorithms: [sac-cvae], predictor: [false]}
  - {scenarios: [approach], algorithms: [sac], predictor: [true]}
  - {scenarios: [approach], algorithms: [sac-cvae], actors: [joint]}
