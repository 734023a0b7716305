"""Stable-Baselines3's SAC on the team seen as one agent, evaluated with marjam's own protocol.

    python examples/train_sb3_sac.py [--steps 5000] [--episodes 10]

SAC reads the global state and outputs the joint action of every UAV
(`marjam.wrappers.JointGymEnv`).  The trained model is then wrapped as a
`marjam.policies.Policy` and played deterministically on the episodes
``marjam run`` / ``marjam eval`` use (seeds 1000, 1001 ...), so its numbers
compare with theirs.  Needs stable-baselines3 (``pip install marjam[sb3]``).
"""

import argparse

import torch
from stable_baselines3 import SAC

from marjam.evaluation import evaluate, format_results
from marjam.wrappers import JointActionPolicy, JointGymEnv

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--scenario", default="approach", help="a shipped scenario name or a scenario file")
parser.add_argument("--steps", type=int, default=5000, help="environment steps (slots) to train for")
parser.add_argument("--learning-starts", type=int, help="random steps before the first update "
                    "(default: half the steps, at most 1000)")
parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes")
args = parser.parse_args()

torch.set_num_threads(1)  # networks this small gain nothing from more threads
env = JointGymEnv(args.scenario, seed=0)
learning_starts = min(1000, args.steps // 2) if args.learning_starts is None else args.learning_starts
model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [256, 256]}, batch_size=128, train_freq=1,
            gradient_steps=1, learning_starts=learning_starts, seed=0)
model.learn(total_timesteps=args.steps)
print(f"trained SAC for {model.num_timesteps} steps on {args.scenario} "
      f"({model.num_timesteps / env.scenario.time.slots:.0f} episodes of {env.scenario.time.slots} slots)")

# marjam's policies act on a batch of copies: global states [B, D] in, joint actions [B, 4 U] out
policy = JointActionPolicy(lambda states: model.predict(states, deterministic=True)[0], name="sb3-sac")
result = evaluate(args.scenario, policy, episodes=args.episodes, seed=1000)
print(format_results(result))
