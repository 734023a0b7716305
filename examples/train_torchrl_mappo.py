"""TorchRL's own MAPPO (or multi-agent SAC) on marjam, evaluated with marjam's own protocol.

    python examples/train_torchrl_mappo.py [--algo mappo|masac] [--steps 20000] [--episodes 10]

The scenario is a batched TorchRL environment (`marjam.torchrl.MarjamTorchEnv`: the agents in
two groups, ``alice`` and ``jammers``, the global state beside them); TorchRL's `Collector`,
`MultiAgentMLP` actors and `ClipPPOLoss` (MAPPO, a centralised critic on the state) or `SACLoss`
(multi-agent SAC, a centralised twin Q per group) train on it, as in TorchRL's multi-agent
tutorials.  The trained actors are then played deterministically on the episodes ``marjam run``
/ ``marjam eval`` use (seeds 1000, 1001 ...; `marjam.torchrl.TorchRLPolicy`), beside the hover
and random floors, so the numbers compare with every other method's.  Needs TorchRL
(``pip install 'marjam[torchrl]'``).

What to expect on approach at the defaults, 20,000 env steps (the budget is rounded up to whole
collections): MAPPO trains in well under a minute and multi-agent SAC (1/8 of an update of batch
256 per env step) in a few, on one thread of a 2-core machine; the script prints each beside the
hover and random floors on the test seeds.  Their measured scores are in benchmarks/README.md,
"Beside learners nobody in this project wrote".
"""

import argparse

import torch

from marjam.evaluation import evaluate, format_comparison
from marjam.runs.settings import TrainConfig
from marjam.policies import make_policy
from marjam.torchrl import MAPPOConfig, MASACConfig, train_mappo, train_masac

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--algo", choices=["mappo", "masac"], default="mappo", help="TorchRL's MAPPO or multi-agent SAC")
parser.add_argument("--scenario", default="approach", help="a shipped scenario name or a scenario file")
parser.add_argument("--steps", type=int, default=20_000, help="environment steps, summed over the copies")
parser.add_argument("--envs", type=int, default=None, help="copies stepped at once (default: the scenario's pace)")
parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes")
parser.add_argument("--out", default=None, help="a run folder for metrics.jsonl, eval.json and the actors' weights")
args = parser.parse_args()

torch.set_num_threads(1)  # networks this small gain nothing from more threads
train = TrainConfig(steps=args.steps, envs=args.envs, eval_every=max(args.steps // 4, 1), eval_episodes=args.episodes,
                    learning_starts=min(2_000, args.steps // 4))
if args.algo == "mappo":  # rollouts of at most a quarter of the budget, so that a short run still learns
    config = MAPPOConfig(rollout_steps=min(MAPPOConfig.rollout_steps, max(args.steps // 4, 1)))
    policy, final = train_mappo(args.scenario, config, train, out=args.out)
else:
    policy, final = train_masac(args.scenario, MASACConfig(), train, out=args.out)
print(f"trained TorchRL {args.algo} for {args.steps:,} env steps on {args.scenario}; the policy of env step "
      f"{final['policy_env_steps']:,} (the best of its evaluations on the validation seeds)")

results = [evaluate(args.scenario, policy, episodes=args.episodes, seed=1000, progress=False)]
for name in ("hover", "random"):
    floor, run_on = make_policy(name, args.scenario, seed=1000)
    results.append(evaluate(run_on, floor, episodes=args.episodes, seed=1000, progress=False))
print(format_comparison(results))
