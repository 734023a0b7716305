# The paper's results section at the paper's budget: 4e5 env steps per run (docs/MODEL.md, "Algorithms", reads the
# paper's "4 x 10^5 training iterations" as env steps), 5 seeds, the weight study w1 = 0.4 ... 0.8
# with w1 + w2 = 1, the appendix's ablation, and the actor-layout comparison.
#
# 190 runs, 7.2e7 env steps of training (the planners are not trained).  On the fast defaults (32 copies, 1/8 of an update of
# batch 256 per env step; issue 14) `marjam experiment` estimates it, before it starts, at about
# 64 CPU-hours: 32 hours on the 2-core machine this project is developed on, more than a day.  The
# estimate is the training rates' time times what claims.yaml's long runs took over it
# (`marjam.experiments.RATE_SHORTFALL`, 2.0).
# `preset: paper` below (one update of batch 128 per env step, 8 copies) reproduces the paper's
# protocol exactly, at about four times the cost.  On Ray:
#   marjam experiment experiments/paper.yaml --ray auto      # on a running cluster
# The results folder must be on storage every node sees.  A stopped run resumes where it stopped.
name: paper
scenarios: [approach, retreat]
algorithms: [sac-cvae, sac, ddpg, td3, ppo, greedy]
budgets: [400000]
seeds: [0, 1, 2, 3, 4]
# preset: paper
train: {eval_every: 10000, eval_episodes: 10}
grids:
  - {}                                                                          # Figs. 4-7
  - {algorithms: [sac-cvae], jamming: [false]}                                  # Fig. 3
  - {scenarios: [extended], algorithms: [sac-cvae], jamming: [true, false]}     # Fig. 11
  - {algorithms: [sac-cvae, sac, ddpg, td3, ppo],
     weights: [[0.4, 0.6], [0.5, 0.5], [0.7, 0.3], [0.8, 0.2]], scenarios: [approach]}   # Fig. 10, Pareto
  - {scenarios: [approach], algorithms: [sac-cvae, sac], predictor: [false]}    # ablation
  - {scenarios: [approach], algorithms: [sac-cvae], actors: [joint]}            # layouts
