# experiments/configs/sac-cvae-fixed-lambda.yaml with the CVAE frozen after 10% of the run's
# updates (cvae_fraction: 0.1; 475 updates, about 5,800 env steps, of a 40,000-step run), where
# the screens' validation curves peak: trained on the buffer its own decoder fills, the CVAE's KL
# falls from 3-4 nats at the peak towards 0, the decoder stops reading the latent and the actor
# loses its say (benchmarks/README.md, "SAC-CVAE's actor"; issue 31).
#   marjam train approach --config experiments/configs/sac-cvae-frozen-early.yaml
algo_config:
  sac-cvae: {alpha_lr: 0.003, regulariser: mean, lambda_without_bonus: true, cvae_fraction: 0.1,
             zeta_value: behaviour, alpha_min: 0.01, q_normalised: false, q_scale: 1.0}
