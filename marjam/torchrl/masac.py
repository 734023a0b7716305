"""TorchRL's own multi-agent SAC on marjam: decentralised actors, centralised twin Q-functions, `SACLoss`.

As TorchRL's ``sota-implementations/multiagent/sac.py`` (continuous actions), with marjam's two
groups (`MarjamTorchEnv`) and, as BenchMARL's MASAC does for several groups, one centralised
critic per group:

- one actor per group, a `MultiAgentMLP` on each agent's own observation giving a `TanhNormal`
  (`marjam.torchrl.networks.build_actor`, the same actors as MAPPO's);
- per group twin soft Q-functions Q_g(s, a_g) on the global state and the group's actions
  (every agent earns the team reward, so each agent of the group reads the same value), their
  targets Polyak-averaged at rate `tau`;
- per group a `SACLoss` (Haarnoja et al. 2018): the soft Bellman target
  ``r + gamma (min_k Q'_k(s', a') - alpha log pi(a' | s'))`` with ``a' ~ pi(. | s')`` (eq. 3 of
  Haarnoja et al. 2018b, TD(0)), the actor's ``alpha log pi - min_k Q_k`` and the temperature's
  loss towards `target_entropy` per agent;
- TorchRL's `Collector` gathers `collect_steps` env steps at a time (uniform random actions for
  the first ``learning_starts``), into a `TensorDictReplayBuffer` of ``buffer_size``
  transitions; then ``updates_per_step`` Adam steps per env step collected (`TrainConfig`'s
  fields: the same budget, warm-up and replay as marjam's own SAC), each on `batch_size`
  transitions.

With ``terminal_at_horizon`` (the default) the end of an episode after N slots is not
bootstrapped past, as marjam's own trainer does (the observation carries the slot).
"""

from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.modules import MLP
from torchrl.objectives import SACLoss, SoftUpdate, ValueEstimators

from ..runs.settings import DEFAULT_BUFFER_SIZE
from ..scenario import load_scenario
from ..validation import setting
from .env import MarjamTorchEnv
from .mappo import terminal_at_horizon
from .networks import ACTIVATIONS, GroupValue, build_actor
from .training import RunLog, episode_returns, prepare


@dataclass
class MASACConfig:
    """Multi-agent SAC's settings: TorchRL's sota multi-agent SAC's (gamma 0.9, tau 0.005, Tanh
    networks of 256, twin Q, gradient clipping) with marjam's own SAC's learning rate and batch
    (TorchRL's lr 5e-5 and batch 4,096 are sized for 60,000-frame collections).  The budget,
    warm-up, replay size and updates per env step are the run's `TrainConfig` fields."""

    gamma: float = setting(0.9, gt=0, lt=1)
    """Discount factor (the paper's and TorchRL's sota config's)."""
    tau: float = setting(0.005, gt=0, le=1)
    """Polyak rate of the target Q-functions."""
    hidden: tuple[int, ...] = setting((256, 256), nonempty=True, ge=1, le=8192)
    """Hidden layers of the actors and the Q-functions."""
    activation: Literal["tanh", "relu"] = "tanh"
    """'tanh' (TorchRL's) or 'relu'."""
    lr: float = setting(3e-4, gt=0, le=1)
    """Adam learning rate of every network and of the temperature (marjam's SAC's)."""
    batch_size: int = setting(256, ge=1, le=65_536)
    """Transitions per update (marjam's SAC's)."""
    collect_steps: int = setting(256, ge=1)
    """Env steps collected between rounds of updates, summed over the copies (rounded up to a
    multiple of them); each round then makes ``collect_steps * updates_per_step`` updates."""
    alpha_init: float = setting(0.1, gt=0)
    """Initial temperature (marjam's SAC's), tuned towards `target_entropy`."""
    target_entropy: float = -4.0
    """Target entropy of each agent's action: -dim(action) (TorchRL's 'auto' would take the whole
    group's action, -4 n)."""
    max_grad_norm: float = setting(2.0, gt=0)
    """Gradients are clipped to this global norm (TorchRL's sota config)."""
    share_params: bool = True
    """The agents of a group share one actor network."""
    terminal_at_horizon: bool = True
    """Do not bootstrap past slot N (marjam's own trainer's reading; False: TorchRL's truncation)."""


def build_losses(env, actors, config, device):
    """One `SACLoss` per group, each with its own centralised twin Q_g(s, a_g)."""
    losses = {}
    state_dim = env.observation_spec["state"].shape[-1]
    for group, agents in env.group_map.items():
        action_dim = len(agents) * env.action_spec[group, "action"].shape[-1]
        q = MLP(in_features=state_dim + action_dim, out_features=1, depth=len(config.hidden),
                num_cells=list(config.hidden), activation_class=ACTIVATIONS[config.activation], device=device)
        qvalue = TensorDictModule(GroupValue(q, len(agents)), in_keys=["state", (group, "action")],
                                  out_keys=[(group, "state_action_value")])
        loss = SACLoss(actor_network=actors[group], qvalue_network=qvalue, num_qvalue_nets=2, delay_qvalue=True,
                       alpha_init=config.alpha_init, target_entropy=config.target_entropy,
                       action_spec=env.full_action_spec_unbatched[group, "action"])
        loss.set_keys(state_action_value=(group, "state_action_value"), action=(group, "action"),
                      log_prob=(group, "action_log_prob"), reward=(group, "reward"), done=(group, "done"),
                      terminated=(group, "terminated"))
        loss.make_value_estimator(ValueEstimators.TD0, gamma=config.gamma)
        losses[group] = loss
    return losses


def train_masac(scenario, config=None, train=None, out=None, progress=True):
    """Train TorchRL's multi-agent SAC on `scenario` for ``train.steps`` env steps (a `TrainConfig`:
    envs, seed, device, threads, learning_starts, updates_per_step, buffer_size and the evaluation
    settings are read).  Returns (policy, final evaluation): a `TorchRLPolicy`."""
    scenario, config = load_scenario(scenario), config or MASACConfig()
    train, device = prepare(train, "torchrl-masac", scenario)
    env = MarjamTorchEnv(scenario, num_envs=train.envs, seed=train.seed, device=device, parallel=False)
    policy, actors = build_actor(env, config, device)
    losses = build_losses(env, actors, config, device)
    updaters = [SoftUpdate(loss, tau=config.tau) for loss in losses.values()]
    parameters = list({id(p): p for loss in losses.values() for p in loss.parameters()}.values())
    optimiser = torch.optim.Adam(parameters, config.lr)
    log = RunLog("torchrl-masac", scenario, train, config, policy, out, progress)

    chunk = -(-config.collect_steps // train.envs) * train.envs
    warmup = -(-train.learning_starts // chunk) * chunk  # whole collections of random actions
    collector = Collector(env, policy, frames_per_batch=chunk, total_frames=-(-train.steps // chunk) * chunk,
                          init_random_frames=warmup, device=device, storing_device=device)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(train.buffer_size or DEFAULT_BUFFER_SIZE, device=device),
                                    batch_size=config.batch_size)
    running, env_steps, owed = np.zeros(train.envs), 0, 0.0
    stats = {}
    for data in collector:
        env_steps += data.numel()
        done = data.get(("next", "done")).squeeze(-1).cpu().numpy()
        finished = episode_returns(data.get(("next", "alice", "reward"))[..., 0, 0].cpu().numpy(), done, running)
        if config.terminal_at_horizon:
            terminal_at_horizon(data, env.group_map)
        buffer.extend(data.reshape(-1))
        if env_steps >= train.learning_starts:
            owed += data.numel() * train.updates_per_step
            rows = []
            while owed >= 1.0:
                owed -= 1.0
                batch = buffer.sample()
                terms = {g: loss(batch) for g, loss in losses.items()}
                total = sum(t["loss_actor"] + t["loss_qvalue"] + t["loss_alpha"] for t in terms.values())
                total.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(parameters, config.max_grad_norm)
                optimiser.step()
                optimiser.zero_grad()
                for updater in updaters:
                    updater.step()
                log.updates += 1
                rows.append([sum(t["loss_actor"].item() for t in terms.values()),
                             sum(t["loss_qvalue"].item() for t in terms.values()),
                             float(np.mean([t["alpha"].item() for t in terms.values()])), float(grad_norm)])
            if rows:
                mean = np.mean(rows, axis=0)
                stats = {"loss_actor": mean[0], "loss_qvalue": mean[1], "alpha": mean[2], "grad_norm": mean[3]}
            collector.update_policy_weights_()
        log.after_batch(env_steps, finished, stats)
        if env_steps >= train.steps:
            break
    collector.shutdown()
    final = log.finish(env_steps)
    return log.policy(), final


__all__ = ["MASACConfig", "train_masac"]
