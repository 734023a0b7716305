# Today's SAC-CVAE defaults with one setting put back to the update of 27b71ef's: the regulariser summed over the joint action, not its mean.
# For the `budget` scenario, where that update paced the budget and today's defaults do not
# (docs/training.md, "Pacing a budget that binds"; issue 31).
#   marjam train budget --config experiments/configs/sac-cvae-regulariser-summed.yaml
algo_config:
  sac-cvae: {regulariser: sum}
