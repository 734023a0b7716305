# Today's SAC-CVAE defaults with one setting put back to the update of 27b71ef's: lambda = 2.5 / mean |Q| on the soft critics, not 1.
# For the `budget` scenario, where that update paced the budget and today's defaults do not
# (docs/training.md, "Pacing a budget that binds"; issue 31).
#   marjam train budget --config experiments/configs/sac-cvae-lambda-normalised.yaml
algo_config:
  sac-cvae: {q_normalised: true, q_scale: 2.5, lambda_without_bonus: false}
