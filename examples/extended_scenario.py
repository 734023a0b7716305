"""The extended scenario: three jammers against three Eves, in a plain PettingZoo loop.

Each Eve starts in one jammer's box (`approach`, `retreat`, `random_walk`);
jammer j flies towards the last place it saw Eve j and whispers (0.2 mW),
Alice flies towards the vessel and spreads her budget over the slots.  The
objective of this scenario is the minimum total secrecy rate over the Eves,
``min_m sum_n max(0, R_M - R_Em)`` (SPEC 3).  Run it with
``python examples/extended_scenario.py``.
"""

import numpy as np

import marjam
from marjam.uav import power_action

env = marjam.parallel_env("extended", seed=0)
scenario = env.scenario
step_m = scenario.uav.max_speed_h_mps * scenario.time.slot_s  # the farthest a UAV flies in one slot
jammers = env.possible_agents[1:]
eves = [f"eve_{m}" for m in range(scenario.n_eves)]


ALICE_POWER = power_action(scenario.constraints, scenario.constraints.p_total_mw / scenario.time.slots)
JAMMER_POWER = power_action(scenario.constraints, 0.2)  # 0.2 mW


def entry(agent, observation, name):
    return observation[env.observation_layouts[agent].index(name)]


def towards(agent, observation, target_xy, power):
    """[dx, dy, 0, power] moving `agent` towards `target_xy` (None: stay), at most one slot's flight."""
    if target_xy is None:
        return np.array([0.0, 0.0, 0.0, power], dtype=np.float32)
    here = np.array([entry(agent, observation, "self.x_m"), entry(agent, observation, "self.y_m")])
    delta = (np.asarray(target_xy) - here) / step_m
    norm = np.linalg.norm(delta)
    if norm > 1:
        delta /= norm
    return np.array([delta[0], delta[1], 0.0, power], dtype=np.float32)


def last_seen(agent, observation, eve):
    """The most recent observed [x, y] of `eve` in the agent's history, or None."""
    for k in reversed(range(scenario.observation.history)):
        if entry(agent, observation, f"{eve}.hist[{k}].mask") > 0.5:
            return [entry(agent, observation, f"{eve}.hist[{k}].{axis}_m") for axis in "xy"]
    return None


observations, infos = env.reset(seed=0)
per_eve_total = np.zeros(len(eves))  # sum_n max(0, R_M - R_Em), bit/s/Hz
secrecy_total, energy_total, reward_total = 0.0, 0.0, 0.0
print("slot  " + "  ".join(f"{e} secrecy".rjust(14) for e in eves) + "   (bit/s/Hz)")
while env.agents:
    mu_xy = [entry("alice", observations["alice"], "mu.x_m"), entry("alice", observations["alice"], "mu.y_m")]
    actions = {"alice": towards("alice", observations["alice"], mu_xy, ALICE_POWER)}
    for jammer, eve in zip(jammers, eves):
        actions[jammer] = towards(jammer, observations[jammer], last_seen(jammer, observations[jammer], eve),
                                  JAMMER_POWER)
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
