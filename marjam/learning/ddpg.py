"""DDPG (Lillicrap et al. 2016) and TD3 (Fujimoto et al. 2018), the paper's deterministic baselines.

DDPG: a deterministic actor mu(x) in [-1, 1] (tanh output) is moved up the
critic's gradient, maximising Q(s, mu(x)); the critic regresses on
r + gamma Q'(s', mu'(x')) from slowly tracking (soft-updated) target copies of
both; exploration adds Gaussian noise to the actor's action.  TD3 changes three
things: twin critics and the smaller of their targets (clipped double Q),
clipped noise on the target action (target policy smoothing), and the actor and
the targets updated once every `policy_delay` critic updates.

The critics are centralised (global state, joint action); the actors follow an
actor layout (`marjam.learning.actors`).  As in `marjam.learning.sac`, the
actor's and the critic's losses are summed and back-propagated once, the actor's
seeing the critic frozen: the same step as two separate backwards on the
pre-update critic.
"""

import copy
from dataclasses import dataclass

import torch

from ..validation import setting
from .actor_critic import ActorCritic, frozen, soft_update
from .networks import QEnsemble, ensemble_mlp


@dataclass
class DDPGConfig:
    """DDPG's hyper-parameters: Stable-Baselines3's defaults, except the problem's own batch,
    discount and networks, the same for every algorithm here (the paper's)."""

    batch_size: int = setting(256, ge=1, le=65_536)
    """Minibatch size (the paper: 128, its preset `marjam.runs.settings`; 256 with 1/8 of an
    update per env step reached quality sooner, measured)."""
    gamma: float = setting(0.9, gt=0, lt=1)
    """Discount factor (the paper's)."""
    hidden: tuple[int, ...] = setting((256, 256), nonempty=True, ge=1, le=8192)
    """Hidden layers of the actors and critics (as SAC's)."""
    lr: float = setting(1e-3, gt=0, le=1)
    """Adam learning rate of actors and critics (SB3's default for DDPG and TD3)."""
    tau: float = setting(0.005, gt=0, le=1)
    """Soft update rate of the target networks (SB3, Fujimoto et al.)."""
    exploration_noise: float = setting(0.1, ge=0)
    """Standard deviation of the Gaussian noise added to the action while training (Fujimoto et al.)."""


@dataclass
class TD3Config(DDPGConfig):
    """TD3's hyper-parameters: DDPG's, plus its three changes at Fujimoto et al.'s values."""

    policy_noise: float = setting(0.2, ge=0)
    """Standard deviation of the noise on the target action (target policy smoothing)."""
    noise_clip: float = setting(0.5, ge=0)
    """That noise is clipped to [-noise_clip, noise_clip]."""
    policy_delay: int = setting(2, ge=1)
    """The actor and the targets are updated once every this many critic updates."""


class DDPG(ActorCritic):
    """Deterministic actors per `ActorSpec`, a centralised Q critic, soft target copies of both."""

    config_class = DDPGConfig
    n_critics = 1

    def __init__(self, state_dim, actor_specs, config=None, device="cpu"):
        config = config or self.config_class()
        super().__init__(actor_specs, config)
        self.actor = ensemble_mlp(self.n_networks, self.input_width, self.member_action_dim, config.hidden,
                                  self.members)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.q = QEnsemble(state_dim, self.action_dim, config.hidden, n=self.n_critics)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self._finish(list(self.actor.parameters()) + list(self.q.parameters()), device, config.lr)

    def _actors(self, x, deterministic=False):
        """mu(x), plus the exploration noise (clipped back into [-1, 1]) unless deterministic."""
        action = torch.tanh(self.actor(x))
        if not deterministic:
            action = (action + self.config.exploration_noise * torch.randn_like(action)).clamp(-1.0, 1.0)
        return action, None

    def _target_action(self, batch):
        """mu'(x'): the target actors on the next inputs, as a joint action."""
        return self.joint_action(torch.tanh(self.actor_target(self.stack_inputs(batch, prefix="next_"))))

    def _actor_due(self):
        return True

    def update(self, batch):
        """One critic step on a replay minibatch, and an actor step with the target updates when due.

        batch: 'state', 'next_state', 'action', 'reward', 'done', and each actor's input now and
        next ('alice' and 'next_alice', ...), normalised."""
        cfg = self.config
        state = batch["state"]
        with torch.no_grad():
            next_q = self.q_target(batch["next_state"], self._target_action(batch)).min(0).values
            q_target = batch["reward"] + cfg.gamma * (1.0 - batch["done"]) * next_q
        q_loss = ((self.q(state, batch["action"]) - q_target) ** 2).mean(-1).sum()
        total, stats = q_loss, {"q_loss": q_loss.item()}
        update_actor = self._actor_due()
        if update_actor:
            with frozen(self.q):
                mu, _ = self.policy(batch, deterministic=True)
                actor_loss = -self.q(state, mu)[0].mean()  # the first critic's Q (TD3 as DDPG)
            total = total + actor_loss
            stats["actor_loss"] = actor_loss.item()
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        self.optimizer.step()
        if update_actor:
            soft_update(self.q_target, self.q, cfg.tau)
            soft_update(self.actor_target, self.actor, cfg.tau)
        self.updates += 1
        return stats


class TD3(DDPG):
    """DDPG with twin critics, target policy smoothing and delayed actor updates."""

    config_class = TD3Config
    n_critics = 2

    def _target_action(self, batch):
        action = super()._target_action(batch)
        noise = (self.config.policy_noise * torch.randn_like(action)).clamp(-self.config.noise_clip,
                                                                            self.config.noise_clip)
        return (action + noise).clamp(-1.0, 1.0)

    def _actor_due(self):
        return self.updates % self.config.policy_delay == 0


__all__ = ["DDPG", "DDPGConfig", "TD3", "TD3Config"]
