"""TorchRL's own MAPPO on marjam: decentralised Gaussian actors, a centralised critic, `ClipPPOLoss`.

As TorchRL's multi-agent PPO tutorial (``tutorials/sphinx-tutorials/multiagent_ppo.py``) and its
``sota-implementations/multiagent/mappo_ippo.py``, with marjam's two groups (`MarjamTorchEnv`):

- one actor per group, a `MultiAgentMLP` on each agent's own observation (parameters shared
  within the group: the jammers share one network) giving a `TanhNormal` over ``[dx, dy, dz, p]``;
- one centralised critic V(s) on the global state, shared by the groups (the team reward is
  the same for every agent, so is its value); each group reads it as ``(group, "state_value")``;
- per group a `ClipPPOLoss` (Schulman et al. 2017, eq. 7) with GAE(lambda) advantages (eq. 11
  of Schulman et al. 2016) on that group's keys; the groups' surrogate and entropy terms are
  summed, their critic losses (equal: one critic) averaged;
- TorchRL's `Collector` gathers `rollout_steps` env steps per iteration, then `epochs` passes
  of minibatches of `minibatch_size` transitions, one Adam step each.

The end of an episode after N slots is truncation (the env says so); with
``terminal_at_horizon`` (the default) the learner does not bootstrap past it, as marjam's own
trainer does: the observation carries the slot, and nothing is earned after slot N.
"""

from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.modules import MLP
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from ..scenario import load_scenario
from ..validation import setting
from .env import MarjamTorchEnv
from .networks import ACTIVATIONS, GroupValue, build_actor
from .training import RunLog, episode_returns, prepare


@dataclass
class MAPPOConfig:
    """MAPPO's settings: TorchRL's multi-agent PPO tutorial's (clip 0.2, lambda 0.9, entropy 1e-4,
    lr 3e-4, Tanh networks of 256), sized for marjam's budgets of tens of thousands of env steps
    (the tutorial collects 6,000 frames an iteration and passes over them 30 times), with the
    paper's discount."""

    gamma: float = setting(0.9, gt=0, lt=1)
    """Discount factor (the paper's; TorchRL's sota MAPPO config uses 0.9 too)."""
    lmbda: float = setting(0.9, ge=0, le=1)
    """lambda of GAE (the tutorial's)."""
    hidden: tuple[int, ...] = setting((256, 256), nonempty=True, ge=1, le=8192)
    """Hidden layers of the actors and the critic (the tutorial's depth 2, 256 cells)."""
    activation: Literal["tanh", "relu"] = "tanh"
    """'tanh' (the tutorial's) or 'relu'."""
    lr: float = setting(3e-4, gt=0, le=1)
    """Adam learning rate (the tutorial's)."""
    rollout_steps: int = setting(2048, ge=1)
    """Env steps collected per iteration, summed over the copies (rounded up to a multiple of them)."""
    epochs: int = setting(10, ge=1)
    """Passes over each iteration's data (the tutorial: 30 over 6,000 frames)."""
    minibatch_size: int = setting(256, ge=1, le=65_536)
    """Transitions per Adam step (the tutorial: 400)."""
    clip_epsilon: float = setting(0.2, gt=0)
    """epsilon of the clipped surrogate."""
    entropy_coeff: float = setting(1e-4, ge=0)
    """Weight of the entropy bonus (the tutorial's entropy_eps)."""
    critic_coeff: float = setting(1.0, ge=0)
    """Weight of the critic's loss (ClipPPOLoss's default)."""
    max_grad_norm: float = setting(1.0, gt=0)
    """Gradients are clipped to this global norm (the tutorial's)."""
    share_params: bool = True
    """The agents of a group share one actor network (the tutorial's)."""
    normalize_advantage: bool = False
    """Standardise advantages per minibatch (the tutorial leaves it off, not to normalise across agents)."""
    terminal_at_horizon: bool = True
    """Do not bootstrap past slot N (marjam's own trainer's reading; False: TorchRL's truncation)."""


def build_losses(env, actors, config, device):
    """One `ClipPPOLoss` per group, all on one centralised critic V(s)."""
    critic = MLP(in_features=env.observation_spec["state"].shape[-1], out_features=1, depth=len(config.hidden),
                 num_cells=list(config.hidden), activation_class=ACTIVATIONS[config.activation], device=device)
    losses = {}
    for group, agents in env.group_map.items():
        value = TensorDictModule(GroupValue(critic, len(agents)), in_keys=["state"], out_keys=[(group, "state_value")])
        loss = ClipPPOLoss(actor_network=actors[group], critic_network=value, clip_epsilon=config.clip_epsilon,
                           entropy_coeff=config.entropy_coeff, critic_coeff=config.critic_coeff,
                           normalize_advantage=config.normalize_advantage)
        loss.set_keys(reward=(group, "reward"), action=(group, "action"), sample_log_prob=(group, "action_log_prob"),
                      value=(group, "state_value"), advantage=(group, "advantage"),
                      value_target=(group, "value_target"), done=(group, "done"), terminated=(group, "terminated"))
        loss.make_value_estimator(ValueEstimators.GAE, gamma=config.gamma, lmbda=config.lmbda)
        losses[group] = loss
    return losses


def terminal_at_horizon(data, groups):
    """Mark the episodes' ends (truncations after slot N) terminal, so no value is bootstrapped past them."""
    for key in [("next", "terminated"), *(("next", g, "terminated") for g in groups)]:
        data.set(key, data.get(key) | data.get(key[:-1] + ("truncated",)))


def train_mappo(scenario, config=None, train=None, out=None, progress=True):
    """Train TorchRL's MAPPO on `scenario` for ``train.steps`` env steps (a `TrainConfig`: envs,
    seed, device, threads and the evaluation settings are read; see `check_train_config`).
    Returns (policy, final evaluation): the policy a `TorchRLPolicy` for `marjam.evaluation`."""
    scenario, config = load_scenario(scenario), config or MAPPOConfig()
    train, device = prepare(train, "torchrl-mappo", scenario)
    env = MarjamTorchEnv(scenario, num_envs=train.envs, seed=train.seed, device=device, parallel=False)
    policy, actors = build_actor(env, config, device)
    losses = build_losses(env, actors, config, device)
    parameters = list({id(p): p for loss in losses.values() for p in loss.parameters()}.values())
    optimiser = torch.optim.Adam(parameters, config.lr)
    log = RunLog("torchrl-mappo", scenario, train, config, policy, out, progress)

    rollout = -(-config.rollout_steps // train.envs) * train.envs
    collector = Collector(env, policy, frames_per_batch=rollout, total_frames=-(-train.steps // rollout) * rollout,
                          device=device, storing_device=device)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(rollout, device=device),
                                    sampler=SamplerWithoutReplacement(), batch_size=config.minibatch_size)
    running, env_steps = np.zeros(train.envs), 0
    for data in collector:
        env_steps += data.numel()
        done = data.get(("next", "done")).squeeze(-1).cpu().numpy()
        finished = episode_returns(data.get(("next", "alice", "reward"))[..., 0, 0].cpu().numpy(), done, running)
        if config.terminal_at_horizon:
            terminal_at_horizon(data, env.group_map)
        with torch.no_grad():  # GAE per group, from the critic as it stands
            for loss in losses.values():
                loss.value_estimator(data, params=loss.critic_network_params,
                                     target_params=loss.target_critic_network_params)
        buffer.extend(data.reshape(-1))
        stats = []
        for _ in range(config.epochs):
            for _ in range(max(1, rollout // config.minibatch_size)):
                batch = buffer.sample()
                terms = {g: loss(batch) for g, loss in losses.items()}
                objective = sum(t["loss_objective"] + t["loss_entropy"] for t in terms.values())
                critic_loss = sum(t["loss_critic"] for t in terms.values()) / len(terms)
                (objective + critic_loss).backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(parameters, config.max_grad_norm)
                optimiser.step()
                optimiser.zero_grad()
                log.updates += 1
                stats.append([objective.item(), critic_loss.item(), float(grad_norm)])
        collector.update_policy_weights_()
        mean = np.mean(stats, axis=0)
        log.after_batch(env_steps, finished, {"loss_objective": mean[0], "loss_critic": mean[1], "grad_norm": mean[2]})
        if env_steps >= train.steps:
            break
    collector.shutdown()
    final = log.finish(env_steps)
    return log.policy(), final


__all__ = ["MAPPOConfig", "train_mappo"]
