# Today's SAC-CVAE defaults with the CVAE frozen at the env step where the defaults freeze it at
# the fast pace (475 updates at 1/8 of an update per env step after 2,000 warm-up steps: env step
# 5,800), for runs at the paper's pace of one update per env step (the `budget` scenario's
# default): 3,800 updates there.  At that pace the defaults' 475 updates come at env step 2,475,
# when the buffer holds little but the random warm-up (issue 31).
#   marjam train budget --config experiments/configs/sac-cvae-frozen-at-5800.yaml
algo_config:
  sac-cvae: {cvae_updates: 3800}
