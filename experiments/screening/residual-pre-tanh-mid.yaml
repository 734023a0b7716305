# Issue 31's residual screen between the two: residual 0.7 inside the decoder's tanh. At 1.5 it
# lifted SAC-CVAE on extended far above the defaults (extended-residual-pre-tanh.yaml) and put it
# below them on approach (update-residual-pre-tanh-large.yaml); at 0.3 it was level with them on
# approach and retreat. 0.7 reaches 0.08 mW from the extended decoder's mean lowest jammer power
# (tanh(atanh(-0.844) - 0.7) = -0.959). Same seeds, budget and protocol: judged on the screening
# seeds 3000-3009, beside update-frozen-early.yaml's and extended-sac-cvae.yaml's records.
#   marjam experiment experiments/screening/residual-pre-tanh-mid.yaml
name: residual-pre-tanh-mid
algo_config: {sac-cvae: {residual: 0.7, residual_space: pre-tanh}}
scenarios: [approach, extended, retreat]
algorithms: [sac-cvae]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10, test_seed: 3000}
