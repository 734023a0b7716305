# SAC that coordinates several jammers against several Eves (issue 32): layer-normalised critics,
# with each Eve's position as the LSTM predictor estimates it in every input (--predictor: SAC +
# LSTM) (benchmarks/README.md, "Learners that coordinate"; experiments/coordination-normalised.yaml).
#   marjam train extended --algo sac --predictor --config experiments/configs/sac-coordinating.yaml --steps 120000
algo_config:
  sac: {critic_layer_norm: true}
