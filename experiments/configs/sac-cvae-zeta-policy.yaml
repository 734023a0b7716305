# Today's SAC-CVAE defaults with one setting put back to the update of 27b71ef's: zeta against the soft V of J_V, the paper's, not a behaviour value.
# For the `budget` scenario, where that update paced the budget and today's defaults do not
# (docs/training.md, "Pacing a budget that binds"; issue 31).
#   marjam train budget --config experiments/configs/sac-cvae-zeta-policy.yaml
algo_config:
  sac-cvae: {zeta_value: policy}
