"""PPO (Schulman et al. 2017), the paper's on-policy baseline, with a centralised value function.

Each actor is a diagonal Gaussian on its input (mean from an MLP, a learnt
state-independent log standard deviation); the action sent to the simulator
is the sample clipped to [-1, 1], the log-density that of the unclipped sample
(as Stable-Baselines3 does).  The value function V(s) reads the global state
(as MAPPO's centralised critic).  Learning alternates a rollout of
`rollout_steps` env steps with `epochs` passes of minibatch steps on the
clipped surrogate objective, advantages from GAE(lambda).
"""

from dataclasses import dataclass

import torch
from torch import nn

from ..validation import setting
from .actor_critic import ActorCritic
from .networks import ensemble_mlp, mlp


@dataclass
class PPOConfig:
    """PPO's hyper-parameters: Stable-Baselines3's defaults (Schulman et al.'s), except the
    problem's own discount and networks, the same for every algorithm here (the paper's)."""

    gamma: float = setting(0.9, gt=0, lt=1)
    """Discount factor (the paper's)."""
    hidden: tuple[int, ...] = setting((256, 256), nonempty=True, ge=1, le=8192)
    """Hidden layers of the actors and the value net (as SAC's)."""
    lr: float = setting(3e-4, gt=0, le=1)
    """Adam learning rate."""
    rollout_steps: int = setting(2048, ge=1)
    """Env steps per rollout, summed over the copies (SB3: n_steps 2048 for one env); each copy
    contributes rollout_steps / envs consecutive slots."""
    batch_size: int = setting(64, ge=1, le=65_536)
    """Minibatch size of the optimisation passes."""
    epochs: int = setting(10, ge=1)
    """Passes over each rollout."""
    gae_lambda: float = setting(0.95, ge=0, le=1)
    """lambda of the generalised advantage estimate."""
    clip_range: float = setting(0.2, gt=0)
    """epsilon of the clipped surrogate: the probability ratio is kept within [1 - eps, 1 + eps]."""
    entropy_coef: float = setting(0.0, ge=0)
    """Weight of the entropy bonus."""
    value_coef: float = setting(0.5, ge=0)
    """Weight of the value loss."""
    max_grad_norm: float = setting(0.5, gt=0)
    """Gradients are clipped to this global norm."""
    initial_log_std: float = 0.0
    """Initial log standard deviation of every action dimension."""
    normalize_advantage: bool = True
    """Standardise the advantages within each minibatch."""


def generalised_advantages(rewards, values, dones, last_value, gamma, lam):
    """GAE(lambda) advantages and returns for a rollout [T, B]; `dones[t]` ends the episode after
    step t (no bootstrap across it), `last_value` [B] is V of the state after the last step."""
    advantages = torch.zeros_like(rewards)
    running = torch.zeros_like(last_value)
    for t in reversed(range(len(rewards))):
        next_value = last_value if t == len(rewards) - 1 else values[t + 1]
        live = 1.0 - dones[t]
        delta = rewards[t] + gamma * live * next_value - values[t]
        running = delta + gamma * lam * live * running
        advantages[t] = running
    return advantages, advantages + values


class PPO(ActorCritic):
    """Gaussian actors per `ActorSpec`, a centralised V(s), the clipped surrogate objective."""

    config_class = PPOConfig
    on_policy = True

    def __init__(self, state_dim, actor_specs, config=None, device="cpu"):
        config = config or self.config_class()
        super().__init__(actor_specs, config)
        n, a = self.n_networks, self.member_action_dim
        self.actor = ensemble_mlp(n, self.input_width, a, config.hidden, self.members)  # the means
        self.log_std = nn.Parameter(torch.full((n, 1, a), config.initial_log_std))  # per network
        self.value = mlp(state_dim, 1, config.hidden)
        self._finish(list(self.parameters()), device, config.lr)

    def _distribution(self, x):
        """The actors' Gaussians over their actions [n, B, a], from stacked inputs x [n, B, W]."""
        mean = self.actor(x)
        log_std = self.log_std if self.members is None else self.log_std[list(self.members)]
        return torch.distributions.Normal(mean, log_std.exp().expand_as(mean))

    def _actors(self, x, deterministic=False):
        distribution = self._distribution(x)
        action = distribution.mean if deterministic else distribution.sample()
        return action.clamp(-1.0, 1.0), None

    @torch.no_grad()
    def explore(self, inputs):
        """For a rollout: the unclipped joint sample [B, A], its log-density [B] and V(s) [B]."""
        distribution = self._distribution(self.stack_inputs(inputs))
        sample = distribution.sample()
        log_prob = distribution.log_prob(sample).sum(-1).sum(0)
        return self.joint_action(sample), log_prob, self.state_value(inputs["state"])

    @torch.no_grad()
    def state_value(self, state):
        return self.value(state).squeeze(-1)

    def update(self, rollout):
        """`epochs` passes of shuffled minibatches over a rollout: a dict of [N, ...] tensors, the
        actors' inputs and 'state' by key, 'action' (unclipped samples), 'log_prob',
        'advantage', 'return'.  Returns the losses averaged over the minibatch steps."""
        cfg = self.config
        n = len(rollout["action"])
        totals = {"policy_loss": 0.0, "value_loss": 0.0, "entropy": 0.0, "clip_fraction": 0.0, "approx_kl": 0.0}
        steps = 0
        for _ in range(cfg.epochs):
            for index in torch.randperm(n, device=self.device).split(cfg.batch_size):
                distribution = self._distribution(self.stack_inputs({s.input_key: rollout[s.input_key][index]
                                                                     for s in self.actor_specs}))
                log_prob = distribution.log_prob(self.split_action(rollout["action"][index])).sum(-1).sum(0)
                advantage = rollout["advantage"][index]
                if cfg.normalize_advantage and len(index) > 1:
                    advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
                log_ratio = log_prob - rollout["log_prob"][index]
                ratio = log_ratio.exp()
                surrogate = torch.min(ratio * advantage,
                                      ratio.clamp(1.0 - cfg.clip_range, 1.0 + cfg.clip_range) * advantage)
                policy_loss = -surrogate.mean()
                value_loss = ((self.value(rollout["state"][index]).squeeze(-1) - rollout["return"][index]) ** 2).mean()
                entropy = distribution.entropy().sum(-1).sum(0).mean()
                loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * entropy
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                nn.utils.clip_grad_norm_(self.parameters(), cfg.max_grad_norm, foreach=True)
                self.optimizer.step()
                self.updates += 1
                steps += 1
                with torch.no_grad():
                    totals["policy_loss"] += policy_loss.item()
                    totals["value_loss"] += value_loss.item()
                    totals["entropy"] += entropy.item()
                    totals["clip_fraction"] += ((ratio - 1.0).abs() > cfg.clip_range).float().mean().item()
                    totals["approx_kl"] += ((ratio - 1.0) - log_ratio).mean().item()  # Schulman's k3 estimator
        return {k: v / steps for k, v in totals.items()}


__all__ = ["PPO", "PPOConfig", "generalised_advantages"]
