"""What every learning algorithm offers the trainer and the trained policies.

An `Agent` holds one actor per `ActorSpec` (see `marjam.learning.actors`) and
centralised critics on the global state.  The trainer feeds it normalised
inputs, ``{'state': [B, Ds], agent: [B, D_agent]}`` tensors, and asks for
actions in [-1, 1]; off-policy agents learn from replay minibatches
(`update(batch)`), on-policy ones from rollouts (see `marjam.learning.ppo`).
Subclasses write `_actor` and `update`; acting, checkpoints and the optimiser
are shared.
"""

from dataclasses import asdict

import torch
from torch import nn


class Agent(nn.Module):
    """Actors per `ActorSpec`, critics, one optimiser; `updates` counts gradient updates."""

    on_policy = False
    """True for agents that learn from their own fresh rollouts (PPO) rather than a replay buffer."""

    def __init__(self, actor_specs, config):
        super().__init__()
        self.config = config
        self.actor_specs = list(actor_specs)
        self.action_dim = sum(spec.action_dim for spec in self.actor_specs)
        self.updates = 0
        self.device = torch.device("cpu")

    def _finish(self, parameter_groups, device, lr):
        """Move to `device` and build the one Adam over `parameter_groups` (parameters or param-group
        dicts).  A parameter that gets no gradient in an update (a frozen CVAE, TD3's actor between its
        delayed updates) is skipped by that step, so one optimiser serves networks updated at
        different rates."""
        self.to(device)
        self.device = torch.device(device)
        self.optimizer = torch.optim.Adam(parameter_groups, lr=lr, foreach=True)

    # --- acting ---------------------------------------------------------------
    def _actor(self, spec, x, deterministic=False):
        """One actor's action [B, spec.action_dim] in [-1, 1] for input x, and the log-density of a
        sampled action (None where the policy has none or when deterministic)."""
        raise NotImplementedError

    def policy(self, inputs, deterministic=False, **options):
        """The joint action [B, action_dim] and the actors' summed log-density (None if any lacks
        one); `options` go to every `_actor` call (SAC-CVAE: the condition zeta)."""
        actions, log_probs = [], []
        for spec in self.actor_specs:
            action, log_prob = self._actor(spec, inputs[spec.input_key], deterministic, **options)
            actions.append(action)
            log_probs.append(log_prob)
        log_prob = None if any(lp is None for lp in log_probs) else sum(log_probs)
        return torch.cat(actions, dim=-1), log_prob

    @torch.no_grad()
    def act(self, inputs, deterministic=False):
        """The joint action in [-1, 1]: the policy's mode, or an exploring action."""
        return self.policy(inputs, deterministic)[0]

    @torch.no_grad()
    def single_actor_action(self, spec, x, deterministic=True):
        """The action of one actor from its own input alone (decentralised execution)."""
        return self._actor(spec, x, deterministic)[0]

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


class frozen:
    """Within the block, the modules' parameters take no gradient (inputs still do)."""

    def __init__(self, *modules):
        self.parameters = [p for m in modules for p in m.parameters()]

    def __enter__(self):
        for p in self.parameters:
            p.requires_grad_(False)

    def __exit__(self, *exc):
        for p in self.parameters:
            p.requires_grad_(True)


def soft_update(target, source, tau):
    """target <- target + tau (source - target), parameter by parameter, in one fused call."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
