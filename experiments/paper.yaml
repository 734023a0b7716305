# The paper's results section at the paper's budget: 4e5 env steps per run (SPEC 11 reads the
# paper's "4 x 10^5 training iterations" as env steps), 5 seeds, the weight study w1 = 0.4 ... 0.8
# with w1 + w2 = 1, the appendix's ablation, and the actor-layout comparison.
#
# A cluster-sized job: 195 runs, 7.4e7 env steps of training.  On the 2-core machine this
# project is developed on, one thread per run, the measured training throughput (approach:
# SAC-CVAE 78, SAC 150, DDPG 172, TD3 184, PPO 1534 env steps/s; extended SAC-CVAE 45;
# benchmarks/README.md) puts it at about 156 hours of CPU time: 3.3 days on 2 cores.  On Ray:
#   marjam experiment experiments/paper.yaml --ray auto      # on a running cluster
# The results folder must be on storage every node sees.  A stopped run resumes where it stopped.
name: paper
scenarios: [approach, retreat]
algorithms: [sac-cvae, sac, ddpg, td3, ppo, greedy]
budgets: [400000]
seeds: [0, 1, 2, 3, 4]
train: {envs: 8, eval_every: 10000, eval_episodes: 10}
grids:
  - {}                                                                          # Figs. 4-7
  - {algorithms: [sac-cvae], jamming: [false]}                                  # Fig. 3
  - {scenarios: [extended], algorithms: [sac-cvae], jamming: [true, false]}     # Fig. 11
  - {algorithms: [sac-cvae, sac, ddpg, td3, ppo],
     weights: [[0.4, 0.6], [0.5, 0.5], [0.7, 0.3], [0.8, 0.2]], scenarios: [approach]}   # Fig. 10, Pareto
  - {scenarios: [approach], algorithms: [sac-cvae, sac], predictor: [false]}    # ablation
  - {scenarios: [approach], algorithms: [sac-cvae], actors: [joint]}            # layouts
