# SAC-CVAE's update as the paper describes it, with its actor learning (docs/MODEL.md,
# "Algorithms"; issue 31): the temperature at its own learning rate, A2PO's mean regulariser,
# lambda on the Q less the entropy bonus, and the CVAE frozen after 80% of the run's updates.
#   marjam train approach --config experiments/configs/sac-cvae-learning-actor.yaml
algo_config:
  sac-cvae: {alpha_lr: 0.003, regulariser: mean, lambda_without_bonus: true, cvae_fraction: 0.8}
