"""The extended scenario: three jammers against three Eves, in a plain PettingZoo loop.

Each Eve starts in one jammer's box (`approach`, `retreat`, `random_walk`).  The controller is
marjam's `heuristic` policy (`marjam.policies.HeuristicPolicy`): jammer j flies towards the last
place it saw Eve j and whispers (0.2 mW), Alice flies towards the vessel and spreads her budget
over the slots.  The objective of this scenario is the minimum total secrecy rate over the Eves,
``min_m sum_n max(0, R_M - R_Em)`` (docs/MODEL.md, "Channels and rates").  Run it with
``python examples/extended_scenario.py``.  What to expect: on this episode (seed 0) a
minimum total secrecy of 270.3 bit/s/Hz (against eve_0) and a total reward of 131.1; hover, which
does not move, scores -9.8 on the test seeds (`marjam run extended --policy hover`).
"""

import numpy as np

import marjam
from marjam.policies import HeuristicPolicy

env = marjam.parallel_env("extended", seed=0)
scenario = env.scenario
jammers = env.possible_agents[1:]
eves = [f"eve_{m}" for m in range(scenario.n_eves)]
policy = HeuristicPolicy(scenario)

observations, infos = env.reset(seed=0)
per_eve_total = np.zeros(len(eves))  # sum_n max(0, R_M - R_Em), bit/s/Hz
secrecy_total, energy_total, reward_total = 0.0, 0.0, 0.0
print("slot  " + "  ".join(f"{e} secrecy".rjust(14) for e in eves) + "   (bit/s/Hz)")
while env.agents:
    # a batch of one: Alice's observation [1, D], the jammers' [1, J, D], the state [1, D_state]
    batch = policy.act(observations["alice"][None], np.stack([observations[j] for j in jammers])[None],
                       env.state()[None])
    actions = {agent: batch[0, u].astype(np.float32) for u, agent in enumerate(env.agents)}
    observations, rewards, terminations, truncations, infos = env.step(actions)
    info = infos["alice"]
    per_eve_total += info["secrecy_rate_per_eve"]
    secrecy_total += info["secrecy_rate"]
    energy_total += sum(info["energy_j"].values())
    reward_total += info["reward"]
    if info["slot"] % 10 == 0:
        print(f"{info['slot']:4d}  " + "  ".join(f"{c:14.3f}" for c in info["secrecy_rate_per_eve"]))

print("total secrecy rate per Eve: " + ", ".join(f"{e} {t:.2f} bit/s/Hz" for e, t in zip(eves, per_eve_total)))
print(f"min total secrecy rate {per_eve_total.min():.2f} bit/s/Hz ({eves[int(per_eve_total.argmin())]}); "
      f"total secrecy rate (sum of per-slot minima) {secrecy_total:.2f} bit/s/Hz")
print(f"total propulsion energy {energy_total:,.1f} J (all {len(env.possible_agents)} UAVs); "
      f"total reward {reward_total:.3f} (no unit)")
