# What tuning bought (issue 15): SAC-CVAE on approach with the settings `marjam tune` found
# (experiments/configs/approach-sac-cvae-tuned.yaml, the best of the study whose trials are in
# experiments/records/tuning/: 20,000 env steps a trial, seed 0, judged on the validation seeds),
# trained at the claims budget on 5 seeds and judged on the test seeds 1000-1009, which tuning
# never evaluated.  The defaults to compare with are claims.yaml's runs: same scenario, budget,
# seeds and evaluation.
#   marjam experiment experiments/tuned.yaml && marjam report results/claims results/tuned --no-upper-bound
name: tuned
config: experiments/configs/approach-sac-cvae-tuned.yaml
scenarios: [approach]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10}
algo_config: {sac-cvae: {residual: 0.0, residual_space: action}}  # as it ran: no residual, the default through eeaa927 (over the tuned config's)
