"""How an agent learns from the trainer's stream of batched transitions.

The trainer steps B copies at once and, each step, asks its learner for the
actions (`explore`), hands it the transitions (`record`) and lets it learn
(`learn`).  Off-policy agents (SAC, SAC-CVAE, DDPG, TD3) keep a replay buffer
and make `updates_per_step` gradient updates per env step after a warm-up of
uniform random actions; on-policy agents (PPO) collect a rollout of their own
actions and learn from it once it is full.
"""

import numpy as np
import torch

from .ppo import generalised_advantages
from .replay import ReplayBuffer


def normalise(normalisers, raw, device):
    """{key: normalised float32 tensor on `device`} for raw arrays keyed like the normalisers."""
    return {k: normalisers[k](torch.as_tensor(v, device=device)) for k, v in raw.items()}


WARMUP_NOISE = 0.3
"""Std of the Gaussian noise on each entry of a heuristic warm-up action (`TrainConfig.warmup`), in
action units of [-1, 1]: enough spread around the heuristic for the critics to compare actions
near it [choice]."""


class OffPolicyLearner:
    """A replay buffer; warm-up actions for `learning_starts` env steps (uniform random, or the
    heuristic's perturbed: `TrainConfig.warmup`), then the agent's exploring actions and
    `updates_per_step` updates per env step."""

    def __init__(self, agent, normalisers, dims, config, env_steps=0):
        self.agent, self.normalisers, self.config = agent, normalisers, config
        self.buffer = ReplayBuffer(config.buffer_size, dims, agent.action_dim, agent.device, seed=config.seed)
        self.rng = np.random.default_rng(config.seed + env_steps)
        self.updates_done = self._updates_due(env_steps)
        agent.planned_updates = self._updates_due(config.steps)

    def _updates_due(self, env_steps):
        return int(max(0, env_steps - self.config.learning_starts) * self.config.updates_per_step)

    def explore(self, raw, env_steps, demonstration=None):
        """The joint actions [B, A] to take: during the warm-up uniform random ones, or, given a
        `demonstration` [B, A] (the heuristic's), it perturbed by `WARMUP_NOISE` and clipped."""
        if self.warming_up(env_steps):
            shape = (len(raw["state"]), self.agent.action_dim)
            if demonstration is None:
                return self.rng.uniform(-1.0, 1.0, shape)
            return np.clip(demonstration + WARMUP_NOISE * self.rng.standard_normal(shape), -1.0, 1.0)
        return self.agent.act(normalise(self.normalisers, raw, self.agent.device)).cpu().numpy()

    def warming_up(self, env_steps):
        """Whether the actions at `env_steps` are the warm-up's."""
        return env_steps < self.config.learning_starts

    def record(self, raw, action, reward, stored_next, done):
        self.buffer.add(raw, action, reward, stored_next, done)

    def learn(self, env_steps):
        """The updates due by `env_steps`; the last one's losses, or {} if none was due.  Until
        the buffer holds `learning_starts` transitions (after a resume without the saved buffer)
        the updates due are skipped, not made up later."""
        if self.buffer.size < min(self.config.learning_starts, self.buffer.capacity):
            self.updates_done = self._updates_due(env_steps)
            return {}
        stats = {}
        for _ in range(self._updates_due(env_steps) - self.updates_done):
            self.last_batch = self.sample()
            stats = self.agent.update(self.last_batch)
            self.updates_done += 1
        return stats

    last_batch = None
    """The minibatch of the latest update (None before the first since this learner was built)."""

    def diagnostics(self):
        """The agent's diagnostics (`SAC.diagnostics`) on the latest update's minibatch: {} for an
        agent that has none, or before any update."""
        if self.last_batch is None or not hasattr(self.agent, "diagnostics"):
            return {}
        return self.agent.diagnostics(self.last_batch)

    def state_dict(self):
        """What continues this learner exactly, but its buffer (saved apart: `buffer.state_dict`)."""
        return {"rng": self.rng.bit_generator.state, "updates_done": self.updates_done}

    def load_state_dict(self, state):
        self.rng.bit_generator.state = state["rng"]
        self.updates_done = int(state["updates_done"])

    def sample(self):
        """A normalised replay minibatch."""
        batch = self.buffer.sample(self.agent.config.batch_size)
        for k, normaliser in self.normalisers.items():
            batch[k] = normaliser(batch[k])
            batch[f"next_{k}"] = normaliser(batch[f"next_{k}"])
        return batch


class OnPolicyLearner:
    """Rollouts of the agent's own actions, `rollout_steps / envs` slots per copy, then one update.

    An episode's end (after its N slots, the horizon of the objective) is terminal, as in the
    off-policy learner: no value is bootstrapped across it."""

    def __init__(self, agent, normalisers, dims, config, env_steps=0):
        self.agent, self.normalisers = agent, normalisers
        self.length = max(1, agent.config.rollout_steps // config.envs)
        self.steps, self._pending, self._next_state = [], None, None

    def explore(self, raw, env_steps, demonstration=None):
        """Its own sampled actions, always (no warm-up: `TrainConfig.warmup` is refused for it)."""
        inputs = normalise(self.normalisers, raw, self.agent.device)
        sample, log_prob, value = self.agent.explore(inputs)
        self._pending = inputs, sample, log_prob, value
        return sample.clamp(-1.0, 1.0).cpu().numpy()

    def record(self, raw, action, reward, stored_next, done):
        inputs, sample, log_prob, value = self._pending
        device = self.agent.device
        self.steps.append((inputs, sample, log_prob, value,
                           torch.as_tensor(reward, dtype=torch.float32, device=device),
                           torch.as_tensor(done, dtype=torch.float32, device=device)))
        self._next_state = stored_next["state"]

    buffer = None
    """On-policy: no replay buffer; the rollout in progress is part of `state_dict`."""

    def diagnostics(self):
        return {}

    def state_dict(self):
        return {"steps": [list(step) for step in self.steps], "next_state": self._next_state}

    def load_state_dict(self, state):
        """The rollout in progress, its tensors back on the agent's device (a checkpoint holds them on the CPU)."""
        self.steps = [tuple(_on(self.agent.device, part) for part in step) for step in state["steps"]]
        self._next_state = state["next_state"]

    def learn(self, env_steps):
        """One PPO update once the rollout is full; its losses, or {} while it fills."""
        if len(self.steps) < self.length:
            return {}
        inputs, samples, log_probs, values, rewards, dones = zip(*self.steps)
        next_state = self.normalisers["state"](torch.as_tensor(self._next_state, device=self.agent.device))
        advantages, returns = generalised_advantages(
            torch.stack(rewards), torch.stack(values), torch.stack(dones), self.agent.state_value(next_state),
            self.agent.config.gamma, self.agent.config.gae_lambda)
        rollout = {k: torch.cat([step[k] for step in inputs]) for k in inputs[0]}
        rollout.update(action=torch.cat(samples), log_prob=torch.cat(log_probs),
                       advantage=advantages.reshape(-1), **{"return": returns.reshape(-1)})
        self.steps.clear()
        return self.agent.update(rollout)


def _on(device, value):
    """`value` (a tensor, or a dict of them) on `device`."""
    if isinstance(value, dict):
        return {k: _on(device, v) for k, v in value.items()}
    return value.to(device)


def make_learner(agent, normalisers, dims, config, env_steps=0):
    cls = OnPolicyLearner if agent.on_policy else OffPolicyLearner
    return cls(agent, normalisers, dims, config, env_steps)
