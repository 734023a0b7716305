# Issue 31's screen: SAC-CVAE at today's defaults (the update as the paper describes it: the
# temperature's own learning rate, A2PO's mean regulariser, lambda without the entropy bonus, the
# CVAE frozen after 80% of the updates), as update-27b71ef.yaml runs the update before them.
#   marjam experiment experiments/screening/update.yaml
name: update
scenarios: [approach, retreat]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
