# Issue 31's screen after the defaults moved: today's defaults (the CVAE frozen early) with the
# bounded residual actor (residual: 0.3, BCQ's perturbation). At 400,000 env steps on retreat the
# frozen decoder cannot reach SAC's actions: along SAC's episodes, SAC's Alice x-move lies outside
# the range the decoder reaches over its latent box in 33% of the slots (benchmarks/README.md, "What bounds
# it short of SAC"), and a residual lets the actor move the executed action past it. Beside
# update-frozen-early.yaml (the defaults' screen): 5 training seeds on approach and retreat at the
# claims budget, judged on the screening seeds 3000-3009 (test_seed), never the test seeds.
#   marjam experiment experiments/screening/update-residual.yaml
name: update-residual
algo_config: {sac-cvae: {residual: 0.3, residual_space: action}}  # as it ran: in action units, the default through eeaa927
scenarios: [approach, retreat]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
