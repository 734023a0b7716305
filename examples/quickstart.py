"""Quickstart: one episode of the `approach` scenario in a plain PettingZoo loop.

The controller is marjam's `heuristic` policy (`marjam.policies.HeuristicPolicy`), twenty lines
of hand-written rules: Alice flies towards the vessel (the MU) as far as her box allows and
spreads her power budget evenly over the slots; the jammer flies towards the last place it saw
the Eve and whispers (0.2 mW): close above the Eve that drowns it, while hardly reaching the MU.
Run it with ``python examples/quickstart.py``; ``--png FILE`` also draws the episode's 3D paths
and secrecy rate.  What to expect: on this episode (seed 0) a total reward of 182.9 and a total
secrecy rate of 327.0 bit/s/Hz, far above the hover policy's (38.1 and 86.0 on the test seeds);
`marjam run approach --policy heuristic` runs it on the 10 test episodes.
"""

import argparse

import numpy as np

import marjam
from marjam.viz.palette import TOTAL, agent_colour, rgb01
from marjam.policies import HeuristicPolicy

env = marjam.parallel_env("approach", seed=0)
scenario = env.scenario
policy = HeuristicPolicy(scenario)

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--png", help="also save a figure of the episode to this PNG file")
args = parser.parse_args()

observations, infos = env.reset(seed=0)
paths = {name: [xyz] for name, xyz in infos["alice"]["positions"].items()}
secrecy = []
totals = {"secrecy": 0.0, "reward": 0.0, "energy": {agent: 0.0 for agent in env.possible_agents}}
print("slot  secrecy (bit/s/Hz)  R_M (bit/s/Hz)  energy per UAV (J)        reward")
while env.agents:
    # marjam's policies act on batches of copies: here a batch of one, from each agent's own observation
    batch = policy.act(observations["alice"][None], np.stack([observations["bob_0"]])[None], env.state()[None])
    actions = {agent: batch[0, u].astype(np.float32) for u, agent in enumerate(env.agents)}
    observations, rewards, terminations, truncations, infos = env.step(actions)
    info = infos["alice"]
    for name, xyz in info["positions"].items():
        paths[name].append(xyz)
    secrecy.append(info["secrecy_rate"])
    totals["secrecy"] += info["secrecy_rate"]
    totals["reward"] += info["reward"]
    for agent, joules in info["energy_j"].items():
        totals["energy"][agent] += joules
    if info["slot"] % 10 == 0 or info["slot"] == 1:
        energy = ", ".join(f"{a} {e:.1f}" for a, e in info["energy_j"].items())
        print(f"{info['slot']:4d}  {info['secrecy_rate']:18.3f}  {info['rate_mu']:14.3f}  {energy:24s}  "
              f"{info['reward']:8.4f}")

print(f"total secrecy rate {totals['secrecy']:.2f} bit/s/Hz over {scenario.time.slots} slots")
print("total propulsion energy " + ", ".join(f"{a} {e:,.1f} J" for a, e in totals["energy"].items())
      + f" (all UAVs {sum(totals['energy'].values()):,.1f} J)")
print(f"total reward {totals['reward']:.3f} (no unit)")

if args.png:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 4.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for name, path in paths.items():  # the colours of the rerun viewer and marjam's figures
        path = np.array(path)
        ax.plot(*path.T, color=rgb01(agent_colour(name)), label=name)
        ax.scatter(*path[-1], color=rgb01(agent_colour(name)), s=20)
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="paths over one episode (dots: end)")
    ax.legend(loc="upper left")
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.plot(np.arange(1, len(secrecy) + 1), secrecy, color=rgb01(TOTAL))
    ax2.set(xlabel="slot", ylabel="secrecy rate (bit/s/Hz)", title="secrecy rate per slot")
    fig.tight_layout()
    fig.savefig(args.png, dpi=110)
    print(f"figure saved to {args.png}")
