# SAC-CVAE's learning actor (experiments/configs/sac-cvae-learning-actor.yaml) with the two levers
# its probes pointed at (benchmarks/README.md, "SAC-CVAE's actor"; issue 31): zeta against a
# behaviour value head, so that the buffer's zeta spans [-1, 1], and a floor under the temperature,
# since every probe peaked early and declined once alpha fell below about 0.005.
#   marjam train approach --config experiments/configs/sac-cvae-behaviour-floor.yaml
algo_config:
  sac-cvae: {alpha_lr: 0.003, regulariser: mean, lambda_without_bonus: true, cvae_fraction: 0.8,
             zeta_value: behaviour, alpha_min: 0.01}
