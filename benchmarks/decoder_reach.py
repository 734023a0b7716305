"""Can a SAC-CVAE run's decoder express another policy's actions?  Along the reference policy's own
episodes, at each slot's optimal condition c* = o || zeta* (docs/MODEL.md, "Algorithms"), the range of
each action entry over the actor's latent box [-s, s]^L (the entry minimised and maximised over
the latent), and how often (and how far) the reference's action lies outside it.  With the CVAE frozen, the actor can only choose
among what the decoder reaches: where a stronger learner (SAC) acts outside that range, the frozen
decoder bounds what SAC-CVAE can score.  `--projected` also plays the reference with each action
replaced by the nearest decoded one (Adam over the latent), the best the decoder could copy of it.

    python benchmarks/decoder_reach.py SAC_CVAE_RUN --reference SAC_RUN|PLANNER
        [--seed 2000] [--episodes 10] [--projected]

The default seeds are the validation seeds 2000-2009, never the test seeds.  The per-entry range is
a generous bound (the decoder reaches the box its ranges span only where the entries move
independently), and a local one (gradient steps from z = 0 find a local extreme).
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from marjam.evaluation import evaluate
from marjam.learning.actor_critic import frozen
from marjam.learning.learners import normalise
from marjam.learning.trained import LearnedPolicy, load_trained
from marjam.policies import POLICIES, Policy, make_policy

DIMENSIONS = ("dx", "dy", "dz", "p")
"""A UAV's action entries (docs/MODEL.md, "Actions")."""
TOLERANCE = 0.05
"""How far outside the range an action must lie to count (the optimised extremes stop a little short)."""


class DecoderView:
    """A SAC-CVAE run's decoder at the optimal condition, for a batch of the simulator's vectors."""

    def __init__(self, trained):
        if not hasattr(trained.agent, "cvae"):
            raise ValueError(f"a SAC-CVAE run's decoder is measured; this run is {trained.config.algo}")
        self.agent, self.normalisers = trained.agent, trained.normalisers
        self.inputs = trained.inputs(trained.scenario)
        self.scenario = trained.scenario
        self.generator = torch.Generator().manual_seed(0)

    def condition(self, obs_alice, obs_bobs, state):
        """c* [n, B, W + 1]: every actor's input with zeta* = 1 (`SACCVAE._condition`)."""
        agent = self.agent
        x = agent.stack_inputs(normalise(self.normalisers, self.inputs.batch(obs_alice, obs_bobs, state), agent.device))
        return agent._condition(x, torch.full((x.shape[1], 1), agent.config.zeta_star, device=x.device))

    def decode(self, latent, condition):
        """The joint action [B, dim] decoded from per-actor latents [n, B, L] (in the box) at `condition`."""
        return self.agent.joint_action(self.agent.cvae.decode(latent, condition))

    @property
    def latent_width(self):
        return self.agent.config.latent_per_action * self.agent.member_action_dim

    def _optimised(self, condition, objective, steps, starts):
        """The decoded joint actions [B, dim] at the latents that minimise `objective(decoded)` [B]
        per copy: Adam over u with z = s tanh(u), from z = 0 and `starts` - 1 random starts, the best kept."""
        scale = self.agent.config.latent_scale
        n, copies = condition.shape[:2]
        repeated = condition.repeat(1, starts, 1)  # start k of copy b at k * copies + b
        u = torch.randn(n, starts * copies, self.latent_width, generator=self.generator)
        u[:, :copies] = 0.0
        u.requires_grad_(True)
        optimiser = torch.optim.Adam([u], lr=0.1)
        with frozen(self.agent.cvae):
            for _ in range(steps):
                loss = objective(self.decode(scale * torch.tanh(u), repeated)).sum()
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
        with torch.no_grad():
            decoded = self.decode(scale * torch.tanh(u), repeated)
            best = objective(decoded).reshape(starts, copies).argmin(0)
            return decoded.reshape(starts, copies, -1)[best, torch.arange(copies)]

    def ranges(self, condition, steps=100, starts=4):
        """(lowest, highest) [B, dim]: each joint action entry minimised and maximised over the latent,
        every entry and sign one copy of the batch."""
        copies, dim = condition.shape[1], self.agent.action_dim
        signs = torch.cat([torch.eye(dim), -torch.eye(dim)])  # [2 dim, dim]: maximise entry j, then minimise it
        repeated = condition.repeat_interleave(2 * dim, dim=1)
        weights = signs.repeat(copies, 1)
        decoded = self._optimised(repeated, lambda a: -(weights.repeat(len(a) // len(weights), 1) * a).sum(-1),
                                  steps, starts).reshape(copies, 2 * dim, dim)
        entries = torch.arange(dim)
        return decoded[:, dim + entries, entries], decoded[:, entries, entries]

    def nearest(self, condition, target, steps=150, starts=4):
        """The decoded joint action [B, dim] nearest `target` [B, dim]."""
        return self._optimised(condition, lambda a: ((a - target.repeat(len(a) // len(target), 1)) ** 2).sum(-1),
                               steps, starts)


class _OnDecoder(Policy):
    """The reference acting, with its action and the decoder's condition at hand for each slot."""

    def __init__(self, reference, view, name):
        self.reference, self.view, self.name = reference, view, name

    def bind(self, simulator):
        self.reference.bind(simulator)

    def _step(self, obs_alice, obs_bobs, state):
        """(the reference's action, it as a joint-action tensor [B, dim], the condition c*)."""
        action = self.reference.act(obs_alice, obs_bobs, state)
        target = torch.as_tensor(action.reshape(len(obs_alice), -1), dtype=torch.float32)
        return action, target, self.view.condition(obs_alice, obs_bobs, state)


class _Measured(_OnDecoder):
    """The reference, acting as itself, with the decoder's range measured at every slot."""

    def __init__(self, reference, view):
        super().__init__(reference, view, reference.name)
        self.outside, self.distance, self.low, self.high = [], [], [], []

    def act(self, obs_alice, obs_bobs, state):
        action, target, condition = self._step(obs_alice, obs_bobs, state)
        low, high = self.view.ranges(condition)
        beyond = torch.maximum(low - target, target - high).clamp(min=0.0)
        self.outside.append((beyond > TOLERANCE).numpy())
        self.distance.append(beyond.numpy())
        self.low.append(low.numpy())
        self.high.append(high.numpy())
        return action


class Projected(_OnDecoder):
    """The reference with each action replaced by the nearest one the decoder reaches."""

    def __init__(self, reference, view):
        super().__init__(reference, view, f"{reference.name}, projected onto the decoder")

    def act(self, obs_alice, obs_bobs, state):
        action, target, condition = self._step(obs_alice, obs_bobs, state)
        return self.view.nearest(condition, target).numpy().astype(np.float64).reshape(action.shape)


def reach(view, reference, episodes=10, seed=2000):
    """{'outside': [dim] share of slots where the reference acts outside the decoder's range (by more
    than TOLERANCE), 'distance': [dim] mean distance outside it, 'low', 'high', 'span': [dim] the
    range's mean lowest and highest entry and mean width, 'reward': the reference's total reward
    (mean, std, min, max)}, over `episodes` episodes from `seed`."""
    measured = _Measured(reference, view)
    result = evaluate(view.scenario, measured, episodes=episodes, seed=seed, progress=False)
    outside, distance, low, high = (np.concatenate(v) for v in (measured.outside, measured.distance,
                                                                 measured.low, measured.high))
    return {"outside": outside.mean(0), "distance": distance.mean(0), "low": low.mean(0), "high": high.mean(0),
            "span": (high - low).mean(0), "reward": result["metrics"]["total_reward"]}


def _reference(name, scenario):
    """A planner by name, or a trained run folder's final policy, on `scenario`."""
    if name in POLICIES:
        return make_policy(name, scenario, seed=0)[0]
    trained = load_trained(name)
    if trained.scenario.name != scenario.name:
        raise ValueError(f"--reference {name} was trained on {trained.scenario.name}, the decoder's run on "
                         f"{scenario.name}: compare them on one scenario")
    return LearnedPolicy(trained.agent, trained.inputs(scenario), trained.normalisers, name=Path(name).name)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", metavar="SAC_CVAE_RUN", help="a trained SAC-CVAE run folder")
    parser.add_argument("--reference", required=True, help="a trained run folder, or a planner's name (hover, greedy)")
    parser.add_argument("--seed", type=int, default=2000, help="first episode seed (default 2000, the validation seeds)")
    parser.add_argument("--episodes", type=int, default=10, help="episodes (default 10)")
    parser.add_argument("--projected", action="store_true",
                        help="also play the reference projected onto the decoder, beside both policies")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    try:
        trained = load_trained(args.run)
        view = DecoderView(trained)
        reference = _reference(args.reference, trained.scenario)
    except (ValueError, FileNotFoundError) as exc:
        parser.error(str(exc))
    result = reach(view, reference, args.episodes, args.seed)
    print(f"{trained.scenario.name}: {reference.name}'s actions against {Path(args.run).name}'s decoder "
          f"at c*, {args.episodes} episodes from seed {args.seed}")
    print("\n| UAV, entry | slots outside the decoder's range | mean distance outside | the range's mean width "
          "| its mean lowest and highest |")
    print("|---|---:|---:|---:|---:|")
    for i, row in enumerate(zip(*(result[k] for k in ("outside", "distance", "span", "low", "high")))):
        outside, distance, span, low, high = row
        print(f"| {view.inputs.agents[i // 4]}, {DIMENSIONS[i % 4]} | {100 * outside:.1f}% | {distance:.3f} | {span:.3f} "
              f"| {low:+.3f} to {high:+.3f} |")
    if args.projected:
        print("\n| policy | total reward |\n|---|---:|")
        scores = {reference.name: result["reward"]}  # measured above: the reference acted as itself
        for policy in (Projected(reference, view),
                       LearnedPolicy(trained.agent, view.inputs, trained.normalisers, name=Path(args.run).name)):
            scored = evaluate(trained.scenario, policy, episodes=args.episodes, seed=args.seed, progress=False)
            scores[policy.name] = scored["metrics"]["total_reward"]
        for name, metric in scores.items():
            print(f"| {name} | {metric['mean']:.1f} ± {metric['std']:.1f} |")


if __name__ == "__main__":
    sys.exit(main())
