"""What every learning algorithm offers the trainer and the trained policies: `ActorCritic` (named so
that "agent" keeps its PettingZoo meaning, a UAV: alice, bob_0, ...).

An `ActorCritic` holds one actor per `ActorSpec` (see `marjam.learning.actors`) and
centralised critics on the global state.  The trainer feeds it normalised
inputs, ``{'state': [B, Ds], agent: [B, D_agent]}`` tensors, and asks for
actions in [-1, 1]; off-policy agents learn from replay minibatches
(`update(batch)`), on-policy ones from rollouts (see `marjam.learning.ppo`).
Subclasses write `_actors` and `update`; acting, checkpoints and the optimiser
are shared.
"""

from contextlib import contextmanager
from dataclasses import asdict

import torch
from torch import nn


class ActorCritic(nn.Module):
    """Actors per `ActorSpec`, critics, one optimiser; `updates` counts gradient updates.

    The actors are one ensemble (`marjam.learning.networks.ensemble_mlp`), member i
    the actor of `actor_specs[i]`: their inputs are stacked into [n, B, W], each
    zero-padded to the widest W, and their actions [n, B, a] laid side by side
    into the joint action [B, n a], UAV after UAV.  Where specs share a network
    (`ActorSpec.network`), the ensemble has one member per network and `members`
    maps each actor to its own; each spec's `identity` fills the last entries of its input.
    """

    on_policy = False
    """True for agents that learn from their own fresh rollouts (PPO) rather than a replay buffer."""

    planned_updates = None
    """The gradient updates the run plans in all (its learner sets it from the run's env steps and
    pace), for what is scheduled over a run (SAC-CVAE's CVAE freeze); None outside a trainer."""

    def __init__(self, actor_specs, config):
        super().__init__()
        self.config = config
        self.actor_specs = list(actor_specs)
        action_dims = {spec.action_dim for spec in self.actor_specs}
        if len(action_dims) != 1:
            raise ValueError(f"the actors of one ensemble must output equally many actions, got {action_dims}")
        self.member_action_dim = action_dims.pop()
        self.action_dim = self.member_action_dim * len(self.actor_specs)
        networks = [i if spec.network is None else spec.network for i, spec in enumerate(self.actor_specs)]
        self.n_networks = max(networks) + 1
        self.members = None if networks == list(range(len(networks))) else tuple(networks)
        """For each actor, the ensemble member it runs on; None: each its own (actor i on member i)."""
        identity = max(len(spec.identity) for spec in self.actor_specs)
        self.input_width = max(spec.input_dim for spec in self.actor_specs) + identity
        rows = [[0.0] * (self.input_width - len(s.identity)) + list(s.identity) for s in self.actor_specs]
        # [n, 1, W] or None; not in the state dict: the layout's, rebuilt from the specs
        self.register_buffer("_identity", torch.tensor(rows).unsqueeze(1) if identity else None, persistent=False)
        self.updates = 0
        self.device = torch.device("cpu")

    def _finish(self, parameter_groups, device, lr):
        """Move to `device` and build the one Adam over `parameter_groups` (parameters or param-group
        dicts).  A parameter that gets no gradient in an update (a frozen CVAE, TD3's actor between its
        delayed updates) is skipped by that step, so one optimiser serves networks updated at
        different rates.  Fused: one kernel for every parameter (twice as fast as foreach here)."""
        self.to(device)
        self.device = torch.device(device)
        self.optimizer = torch.optim.Adam(parameter_groups, lr=lr, fused=True)

    # --- the actor ensemble -------------------------------------------------------
    def stack_inputs(self, inputs, prefix=""):
        """[n, B, W]: actor i's input ``inputs[prefix + input_key]`` zero-padded to W, its identity
        last, in actor order."""
        return self._identified(torch.stack([nn.functional.pad(inputs[prefix + s.input_key],
                                                               (0, self.input_width - s.input_dim))
                                             for s in self.actor_specs]))

    def _identified(self, stacked):
        """Stacked inputs [n, B, W] with each actor's identity in their last entries (which are zeros)."""
        return stacked if self._identity is None else stacked + self._identity

    def joint_action(self, actions):
        """[n, B, a] per-actor actions -> the joint action [B, n a]."""
        return actions.transpose(0, 1).reshape(actions.shape[1], self.action_dim)

    def split_action(self, action):
        """The joint action [B, n a] -> per-actor actions [n, B, a]."""
        return action.reshape(len(action), len(self.actor_specs), self.member_action_dim).transpose(0, 1)

    def _actors(self, x, deterministic=False):
        """Every actor's action [n, B, a] in [-1, 1] from the stacked inputs x [n, B, W], and the
        log-densities [n, B] of sampled actions (None where the policy has none, or deterministic)."""
        raise NotImplementedError

    # --- acting ---------------------------------------------------------------
    def policy(self, inputs, deterministic=False, **options):
        """The joint action [B, action_dim] and the actors' summed log-density [B] (or None);
        `options` go to `_actors` (SAC-CVAE: the condition zeta)."""
        actions, log_prob = self._actors(self.stack_inputs(inputs), deterministic, **options)
        return self.joint_action(actions), (None if log_prob is None else log_prob.sum(0))

    @torch.no_grad()
    def act(self, inputs, deterministic=False, **options):
        """The joint action in [-1, 1]: the policy's mode, or an exploring action (`options` as `policy`'s)."""
        return self.policy(inputs, deterministic, **options)[0]

    @torch.no_grad()
    def single_actor_action(self, spec, x, deterministic=True):
        """The action of one actor from its own input x [B, D] alone (decentralised execution).
        Each input runs through its network alone, so the others' inputs (zeros here) cannot matter."""
        i = self.actor_specs.index(spec)
        stacked = x.new_zeros(len(self.actor_specs), x.shape[0], self.input_width)
        stacked[i, :, :spec.input_dim] = x
        return self._actors(self._identified(stacked), deterministic)[0][i]

    # --- learning and saving ----------------------------------------------------
    def update(self, batch):
        """One learning step; returns {loss name: float}."""
        raise NotImplementedError

    def checkpoint_state(self):
        return {"networks": self.state_dict(), "optimizer": self.optimizer.state_dict(),
                "updates": self.updates, "config": asdict(self.config),
                "actor_specs": [asdict(s) for s in self.actor_specs]}

    def load_checkpoint_state(self, saved):
        self.load_state_dict(saved["networks"])
        self.optimizer.load_state_dict(saved["optimizer"])
        self.updates = saved["updates"]


@contextmanager
def frozen(*modules):
    """Within the block, the modules' parameters take no gradient (inputs still do)."""
    parameters = [p for m in modules for p in m.parameters()]
    for p in parameters:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in parameters:
            p.requires_grad_(True)


def soft_update(target, source, tau):
    """target <- target + tau (source - target), parameter by parameter, in one fused call."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
