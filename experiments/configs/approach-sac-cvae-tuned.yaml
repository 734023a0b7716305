# marjam tune sac-cvae on approach: study 'approach-sac-cvae', trial 100 of 101,
# best validation total reward 207.57 (seeds 2000 on, 20,000 env steps, seed 0).
# The test seeds 1000-1009 were never evaluated.
# Use: marjam train approach --config experiments/configs/approach-sac-cvae-tuned.yaml --steps 20000
algo_config:
  sac-cvae:
    batch_size: 256
    initial_alpha: 0.08074494918770761
    kl_weight: 0.033819237996187274
    lr: 0.00036594657811388675
    q_scale: 2.2496397509751316
    tau: 0.0011688274924232525
train:
  envs: 32
  updates_per_step: 0.09817090464245147
