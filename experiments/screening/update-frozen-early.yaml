# Issue 31's screen, the fourth candidate: update-fixed-lambda.yaml's configuration with the CVAE
# frozen after 10% of the updates (experiments/configs/sac-cvae-frozen-early.yaml), beside
# update-27b71ef.yaml (today's defaults): 5 training seeds on approach and retreat at the claims
# budget, judged on the screening seeds 3000-3009 (test_seed) and the validation seeds, never the
# test seeds.
#   marjam experiment experiments/screening/update-frozen-early.yaml
name: update-frozen-early
config: experiments/configs/sac-cvae-frozen-early.yaml
scenarios: [approach, retreat]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
algo_config: {sac-cvae: {residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927
