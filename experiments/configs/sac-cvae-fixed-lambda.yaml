# experiments/configs/sac-cvae-behaviour-floor.yaml with lambda fixed at 1 (q_normalised: false),
# SAC's own weight on Q: under lambda = q_scale / mean |Q| the Q term's pull on the actors fell
# ninefold over a 40,000-step run as the value's level rose, and the validation score with it
# (benchmarks/README.md, "SAC-CVAE's actor"; issue 31).
#   marjam train approach --config experiments/configs/sac-cvae-fixed-lambda.yaml
algo_config:
  sac-cvae: {alpha_lr: 0.003, regulariser: mean, lambda_without_bonus: true, cvae_fraction: 0.8,
             zeta_value: behaviour, alpha_min: 0.01, q_normalised: false, q_scale: 1.0}
