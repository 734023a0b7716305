# Issue 31's screen, the second candidate: the learning actor with zeta from a behaviour value and
# the temperature floored at 0.01 (experiments/configs/sac-cvae-behaviour-floor.yaml), beside
# update-27b71ef.yaml (today's defaults) and update.yaml (the learning actor): 5 training seeds on
# approach and retreat at the claims budget, judged on the screening seeds 3000-3009 (test_seed)
# and the validation seeds, never the test seeds.
#   marjam experiment experiments/screening/update-behaviour-floor.yaml
name: update-behaviour-floor
config: experiments/configs/sac-cvae-behaviour-floor.yaml
scenarios: [approach, retreat]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
algo_config: {sac-cvae: {residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927
