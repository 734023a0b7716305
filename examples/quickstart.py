"""Quickstart: one episode of the `approach` scenario in a plain PettingZoo loop.

Alice flies towards the vessel (the MU) as far as her box allows and spreads
her power budget evenly over the slots; the jammer flies towards the last
place it saw the Eve and whispers (0.2 mW): close above the Eve that drowns
it, while hardly reaching the MU.  Run it with ``python examples/quickstart.py``;
``--png FILE`` also draws the episode's 3D paths and secrecy rate.
"""

import argparse

import numpy as np

import marjam
from marjam.uav import power_action

env = marjam.parallel_env("approach", seed=0)
scenario = env.scenario
step_m = scenario.uav.max_speed_h_mps * scenario.time.slot_s  # the farthest a UAV flies in one slot


ALICE_POWER = power_action(scenario.constraints, scenario.constraints.p_total_mw / scenario.time.slots)
JAMMER_POWER = power_action(scenario.constraints, 0.2)  # 0.2 mW


def entry(agent, observation, name):
    return observation[env.observation_layouts[agent].index(name)]


def towards(agent, observation, target_xy, power):
    """[dx, dy, 0, power] moving `agent` towards `target_xy`, at most one slot's flight."""
    here = np.array([entry(agent, observation, "self.x_m"), entry(agent, observation, "self.y_m")])
    delta = (np.asarray(target_xy) - here) / step_m
    norm = np.linalg.norm(delta)
    if norm > 1:
        delta /= norm
    return np.array([delta[0], delta[1], 0.0, power], dtype=np.float32)


def last_seen_eve(agent, observation, eve=0):
    """The most recent observed [x, y] of an Eve in the agent's history, or None."""
    for k in reversed(range(scenario.observation.history)):
        if entry(agent, observation, f"eve_{eve}.hist[{k}].mask") > 0.5:
            return [entry(agent, observation, f"eve_{eve}.hist[{k}].{axis}_m") for axis in "xy"]
    return None


parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--png", help="also save a figure of the episode to this PNG file")
args = parser.parse_args()

observations, infos = env.reset(seed=0)
paths = {name: [xyz] for name, xyz in infos["alice"]["positions"].items()}
secrecy = []
totals = {"secrecy": 0.0, "reward": 0.0, "energy": {agent: 0.0 for agent in env.possible_agents}}
print("slot  secrecy (bit/s/Hz)  R_M (bit/s/Hz)  energy per UAV (J)        reward")
while env.agents:
    mu_xy = [entry("alice", observations["alice"], "mu.x_m"), entry("alice", observations["alice"], "mu.y_m")]
    actions = {"alice": towards("alice", observations["alice"], mu_xy, ALICE_POWER)}
    eve_xy = last_seen_eve("bob_0", observations["bob_0"])
    if eve_xy is None:  # not seen yet: hold position
        actions["bob_0"] = np.array([0, 0, 0, JAMMER_POWER], dtype=np.float32)
    else:
        actions["bob_0"] = towards("bob_0", observations["bob_0"], eve_xy, JAMMER_POWER)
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
    colours = {"alice": "tab:blue", "bob_0": "tab:green", "eve_0": "tab:red", "mu": "tab:gray"}
    for name, path in paths.items():
        path = np.array(path)
        ax.plot(*path.T, color=colours.get(name), label=name)
        ax.scatter(*path[-1], color=colours.get(name), s=20)
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="paths over one episode (dots: end)")
    ax.legend(loc="upper left")
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.plot(np.arange(1, len(secrecy) + 1), secrecy)
    ax2.set(xlabel="slot", ylabel="secrecy rate (bit/s/Hz)", title="secrecy rate per slot")
    fig.tight_layout()
    fig.savefig(args.png, dpi=110)
    print(f"figure saved to {args.png}")
