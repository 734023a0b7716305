# The subset of the paper's experiments that decides its claims (issue 14), on the fast defaults:
# approach, retreat and extended; SAC-CVAE, SAC, DDPG, TD3 and PPO against greedy, hover, random
# and the non-jamming approach; 5 seeds (the claims need at least 3).
#
# The budget is where the convergence curves flatten (the mean evaluation over a run's last
# quarter improves by less than 5% on the quarter before): SAC-CVAE on approach at the defaults
# (seed 0, validation seeds) rose to 188 by 17,000 env steps and drifted down after, so 40,000
# steps holds its whole rise and a flat tail; the run ends with its best validation policy.
# On extended every learner's curve was still rising at 40,000 env steps (docs/RESULTS.md, "Have the
# curves flattened?": SAC +23.7%, the others from near 0), so extended runs again at 120,000: every
# learner, so that the claims there (which read a scenario's largest budget) compare them all there.
# The baselines whose curves still rose at those budgets run longer again, each at the budget where
# its curve flattened in the time-to-quality runs (benchmarks/README.md; training seeds 0-2,
# validation episodes): PPO, on-policy, at 600,000 (approach: +3.8% in the last quarter there, +8.6%
# at 400,000), TD3 on approach and DDPG on retreat at 120,000 (TD3 on approach: +2.8%). The report
# reads each learner at its own largest budget. Extended's DDPG and TD3, still near 0 at 120,000
# (docs/RESULTS.md), are not run longer: a quarter of that run gained them 2.5 total reward.
# TD3 on approach rose +17.2% in the last quarter at 120,000 here (two seeds took off, three did
# not), so it runs again at 400,000, where its time-to-quality seed that got that far had flattened;
# it had here too (+3.1%), its seeds still split (docs/RESULTS.md).
# Issue 31 added random_walk, the third Eve pattern the project's users name, under the same
# protocol (every learner, greedy, hover, random and non-jamming SAC-CVAE, 5 seeds, 40,000 env
# steps); the heuristic, a deterministic floor, once per scenario; and SAC-CVAE and SAC at the
# paper's 400,000 env steps on approach and retreat, 5 seeds, so that the claims, which now read
# the learners they compare at one budget, compare them where TD3 was run longest too.
# SAC-CVAE on random_walk ran again at 120,000 env steps, 5 seeds, after its runs at 40,000 were
# level with the heuristic (within two standard errors) while its curve still rose (+6.7% in the
# last quarter): to measure whether the budget is what bounds it there (docs/RESULTS.md, the notes).
# 175 trained runs, 64 planner runs and 12 TorchRL runs before the 400,000-step grid's 20 and
# random_walk's 5 at 120,000 (276 in all): `marjam experiment` prints its estimate before it starts.  Its finished runs are kept in
# experiments/records/claims/ (`python experiments/records.py restore claims` to resume).
#   marjam experiment experiments/claims.yaml && marjam report results/claims
name: claims
scenarios: [approach, retreat, extended, random_walk]
algorithms: [sac-cvae, sac, ddpg, td3, ppo, greedy, hover, random]
budgets: [40000]
seeds: [0, 1, 2, 3, 4]
train: {eval_episodes: 10}
grids:
  - {}
  - {algorithms: [sac-cvae], jamming: [false]}      # the non-jamming approach (Figs. 3 and 11)
  - {scenarios: [extended], algorithms: [sac-cvae, sac, ddpg, td3, ppo], budgets: [120000]}
  - {scenarios: [approach], algorithms: [td3], budgets: [120000]}
  - {scenarios: [retreat], algorithms: [ddpg], budgets: [120000]}
  - {scenarios: [approach, retreat, extended], algorithms: [ppo], budgets: [600000]}
  - {scenarios: [approach], algorithms: [td3], budgets: [400000]}
  # learners nobody in this project wrote (issue 15): TorchRL's MAPPO and multi-agent SAC, the
  # same env steps, beside SAC-CVAE and SAC (the runs above), 3 seeds
  - {scenarios: [approach, extended], algorithms: [torchrl-mappo, torchrl-masac], seeds: [0, 1, 2]}
  # a deterministic floor (the same episodes whatever the seed): one run per scenario (issue 31)
  - {scenarios: [approach, retreat, extended, random_walk], algorithms: [heuristic], seeds: [0]}
  # the paper's budget for SAC-CVAE and SAC, the claims' equal-budget comparisons (issue 31)
  - {scenarios: [approach, retreat], algorithms: [sac-cvae, sac], budgets: [400000]}
  # is the budget what holds SAC-CVAE level with the heuristic on random_walk? (issue 31)
  - {scenarios: [random_walk], algorithms: [sac-cvae], budgets: [120000]}
