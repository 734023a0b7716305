"""Stable-Baselines3's SAC on the team seen as one agent, evaluated with marjam's own protocol.

    python examples/train_sb3_sac.py [--steps 5000] [--episodes 10]

SAC reads the global state and outputs the joint action of every UAV
(`marjam.wrappers.JointGymEnv`).  The trained model is then wrapped as a
`marjam.policies.Policy` and played deterministically on the episodes
``marjam run`` / ``marjam eval`` use (seeds 1000, 1001 ...), so its numbers
compare with theirs.  Needs stable-baselines3 (``pip install marjam[sb3]``).

What to expect: 5,000 env steps is a smoke-sized budget (about 70 s on one core, of which
1,000 random warm-up steps).  SB3's SAC then scores about as well as the hover policy and the
random one on the test seeds (the script prints all three), far below marjam's SAC-CVAE after
the README's 10,000-step main job.  It needs tens of thousands of steps to learn more
(benchmarks/README.md, "Time to quality", times it against marjam's learners).
"""

import argparse

import torch
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from marjam.evaluation import evaluate, format_results
from marjam.wrappers import JointActionPolicy, JointGymEnv

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--scenario", default="approach", help="a shipped scenario name or a scenario file")
parser.add_argument("--steps", type=int, default=5000, help="environment steps (slots) to train for")
parser.add_argument("--learning-starts", type=int, help="random steps before the first update "
                    "(default: half the steps, at most 1000)")
parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes")
args = parser.parse_args()

class ProgressBar(BaseCallback):
    """A tqdm bar of SB3's env steps (SB3's own progress bar needs rich)."""

    def _on_training_start(self):
        self.bar = tqdm(total=self.locals["total_timesteps"], unit="step", desc=f"SB3 SAC on {args.scenario}")

    def _on_step(self):
        self.bar.update(1)
        return True

    def _on_training_end(self):
        self.bar.close()


torch.set_num_threads(1)  # networks this small gain nothing from more threads
env = JointGymEnv(args.scenario, seed=0)
learning_starts = min(1000, args.steps // 2) if args.learning_starts is None else args.learning_starts
model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [256, 256]}, batch_size=128, train_freq=1,
            gradient_steps=1, learning_starts=learning_starts, seed=0)
model.learn(total_timesteps=args.steps, callback=ProgressBar())
print(f"trained SAC for {model.num_timesteps} steps on {args.scenario} "
      f"({model.num_timesteps / env.scenario.time.slots:.0f} episodes of {env.scenario.time.slots} slots); "
      "at 5,000 steps expect about the hover policy's totals (the module docstring)")

# marjam's policies act on a batch of copies: global states [B, D] in, joint actions [B, 4 U] out
policy = JointActionPolicy(lambda states: model.predict(states, deterministic=True)[0], name="sb3-sac")
result = evaluate(args.scenario, policy, episodes=args.episodes, seed=1000)
print(format_results(result))
