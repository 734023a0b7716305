# Today's SAC-CVAE defaults with the CVAE never frozen within a 50,000-env-step run at the paper's
# pace (K = 50,000 updates, the update of 27b71ef's K), for the `budget` scenario, where that
# update's defaults paced the budget (docs/training.md, "Pacing a budget that binds"; issue 31).
#   marjam train budget --config experiments/configs/sac-cvae-never-frozen.yaml
algo_config:
  sac-cvae: {cvae_updates: 50000}
