"""Decentralised execution: each UAV acts from its own observation, with a centrally trained policy.

    python examples/decentralised_execution.py RUN_DIR_OR_CHECKPOINT [--stochastic]

Train one first, e.g. ``marjam train approach --steps 10000 --out runs/quick``.
The policy needs a checkpoint of the `per-agent` actor layout (the default):
each UAV's actor (and, for SAC-CVAE, its decoder) reads only that UAV's
observation; the Eve predictor, when the run used one, works from the
histories the observation itself carries.
"""

import argparse

import marjam
from marjam.learning import DecentralisedPolicy

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("checkpoint", help="a run folder or a checkpoint file")
parser.add_argument("--stochastic", action="store_true", help="sample actions instead of the policy's mean")
args = parser.parse_args()

policy = DecentralisedPolicy.load(args.checkpoint, deterministic=not args.stochastic)
env = marjam.parallel_env(policy.scenario, seed=1000)
observations, infos = env.reset(seed=1000)
secrecy = energy = reward = 0.0
while env.agents:
    # every agent decides alone: policy.act(agent, its own observation)
    actions = {agent: policy.act(agent, observations[agent]) for agent in env.agents}
    observations, rewards, terminations, truncations, infos = env.step(actions)
    info = infos["alice"]
    secrecy += info["secrecy_rate"]
    energy += sum(info["energy_j"].values())
    reward += rewards["alice"]
    if info["slot"] % 20 == 0:
        print(f"slot {info['slot']:3d}: secrecy {info['secrecy_rate']:.3f} bit/s/Hz, "
              f"Alice at {[round(v) for v in info['positions']['alice']]} m, "
              f"powers {', '.join(f'{a} {1e3 * p:.1f} mW' for a, p in info['power_w'].items())}")
print(f"episode (seed 1000): total secrecy rate {secrecy:.2f} bit/s/Hz, total energy {energy:,.0f} J, "
      f"total reward {reward:.2f}")
