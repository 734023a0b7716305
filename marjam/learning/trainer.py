"""The centralised trainer: many simulated episodes at once, one replay buffer, periodic evaluation.

Budgets are env steps summed over the copies stepped at once (SPEC 11):
``steps=50_000, envs=8`` is 50,000 env steps in all, and with
``updates_per_step=1`` as many gradient updates.  A run folder holds
``config.json``, ``metrics.jsonl`` (one line per evaluation), ``checkpoint.pt``
(the latest, written atomically) and ``eval.json`` (the final evaluation).
"""

import json
import time
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..evaluation import evaluate
from ..policies import Policy
from ..scenario import load_scenario, scenario_from_dict
from ..simulator import BatchedSimulator
from .checkpoint import CHECKPOINT_NAME, load_checkpoint, save_checkpoint
from .inputs import NetworkInputs
from .normaliser import RunningNormaliser
from .replay import ReplayBuffer
from .sac import SAC, SACConfig, config_from_dict, joint_specs, per_agent_specs

ALGORITHMS = ("sac-cvae", "sac")
ACTOR_LAYOUTS = ("per-agent", "joint")


@dataclass
class TrainConfig:
    """What a training run does; the algorithm's own hyper-parameters live in `SACConfig`."""

    algo: str = "sac-cvae"
    """'sac-cvae' or 'sac'."""
    steps: int = 50_000
    """Budget in env steps, summed over all copies."""
    envs: int = 8
    """Copies stepped at once (B)."""
    seed: int = 0
    """Seeds the copies (seed + i), the networks and the replay sampling."""
    actor: str = "per-agent"
    """'per-agent' (each UAV's actor on its own observation) or 'joint' (one actor on the state)."""
    device: str = "cpu"
    """'cpu', 'cuda' or 'auto'."""
    threads: int = 1
    """torch CPU threads.  One by default: the networks are small, and on a shared machine
    OpenMP's spinning threads turned a second process into a 30x slowdown here."""
    eval_every: int = 5_000
    """Evaluate (SPEC 12's protocol) and checkpoint every this many env steps (the paper: 80)."""
    eval_episodes: int = 10
    """Episodes per evaluation, seeds eval_seed ... eval_seed + eval_episodes - 1."""
    eval_seed: int = 1000
    """First evaluation seed (SPEC 12)."""
    learning_starts: int = 2_000
    """Env steps of uniform random actions before the first update."""
    updates_per_step: float = 1.0
    """Gradient updates per env step."""
    buffer_size: int = 200_000
    """Replay capacity in transitions."""
    predictor: bool = True
    """Replace each Eve's history by the LSTM's estimate (paper V-C); False keeps the full history."""
    predictor_episodes: int = 200
    """Episodes of the scenario's own Eve patterns the predictor first trains on."""
    predictor_epochs: int = 30
    """Passes over those episodes' histories."""
    predictor_finetune_every: int = 10_000
    """Fine-tune the predictor on histories collected during training every this many env steps."""


def resolve_device(name):
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda was asked for, but torch sees no CUDA device")
    return name


class LearnedPolicy(Policy):
    """A trained agent as a batch policy for `marjam.evaluation.evaluate` (centralised inputs)."""

    def __init__(self, agent, inputs, normalisers, deterministic=True, name="learned"):
        self.agent, self.inputs, self.normalisers = agent, inputs, normalisers
        self.deterministic = deterministic
        self.name = name

    def act(self, obs_alice, obs_bobs, state):
        raw = self.inputs.batch(obs_alice, obs_bobs, state)
        device = self.agent.device
        normalised = {k: self.normalisers[k](torch.as_tensor(v, device=device)) for k, v in raw.items()}
        action = self.agent.act(normalised, self.deterministic)
        return action.cpu().numpy().astype(np.float64).reshape(len(obs_alice), -1, 4)


def build_agent(inputs, config, sac_config, device):
    if config.actor == "per-agent":
        specs = per_agent_specs({a: inputs.dims[a] for a in inputs.agents})
    else:
        specs = joint_specs(inputs.dims["state"], len(inputs.agents))
    return SAC(inputs.dims["state"], specs, sac_config, device)


def build_inputs(scenario, predictor):
    if predictor is None:
        return NetworkInputs(scenario)
    from .predictor import EveEstimateTransform

    return NetworkInputs(scenario, EveEstimateTransform(scenario, predictor))


class Trainer:
    """Trains SAC or SAC-CVAE centrally on a scenario; see the module docstring for the run folder."""

    def __init__(self, scenario, config=None, sac_config=None, out=None, progress=True):
        self.config = config = config or TrainConfig()
        if config.algo not in ALGORITHMS:
            raise ValueError(f"algo must be one of {ALGORITHMS}, got {config.algo!r}")
        if config.actor not in ACTOR_LAYOUTS:
            raise ValueError(f"actor must be one of {ACTOR_LAYOUTS}, got {config.actor!r}")
        if config.steps < 1 or config.envs < 1 or config.eval_every < 1:
            raise ValueError("steps, envs and eval_every must be at least 1")
        self.scenario = load_scenario(scenario)
        self.device = resolve_device(config.device)
        self.sac_config = sac_config or SACConfig(use_cvae=config.algo == "sac-cvae")
        self.out = Path(out) if out is not None else None
        self.progress = progress
        torch.manual_seed(config.seed)
        torch.set_num_threads(config.threads)
        self.predictor = None
        if config.predictor:
            from .predictor import train_predictor

            self.predictor = train_predictor(self.scenario, episodes=config.predictor_episodes,
                                             epochs=config.predictor_epochs, seed=config.seed)
        self._setup()
        self.env_steps = 0
        self.episodes = 0
        self.recent = {"reward": [], "secrecy": []}

    def _setup(self):
        self.inputs = build_inputs(self.scenario, self.predictor)
        self.agent = build_agent(self.inputs, self.config, self.sac_config, self.device)
        self.normalisers = {k: RunningNormaliser(d) for k, d in self.inputs.dims.items()}
        self.buffer = ReplayBuffer(self.config.buffer_size, self.inputs.dims, self.agent.action_dim, self.device,
                                   seed=self.config.seed)

    # --- checkpoints ------------------------------------------------------------
    def checkpoint(self):
        predictor = None
        if self.predictor is not None:
            predictor = {"config": self.predictor.config(), "state_dict": self.predictor.state_dict()}
        return {
            "format": 1,
            "train_config": asdict(self.config),
            "sac": self.agent.checkpoint_state(),
            "normalisers": {k: n.state_dict() for k, n in self.normalisers.items()},
            "predictor": predictor,
            "scenario": self.scenario.to_dict(),
            "scenario_name": self.scenario.name,
            "env_steps": self.env_steps,
            "episodes": self.episodes,
        }

    @classmethod
    def resume(cls, run_dir, steps=None, progress=True):
        """Continue the run in `run_dir` from its latest checkpoint (to `steps` env steps in all)."""
        saved = load_checkpoint(run_dir)
        config = TrainConfig(**saved["train_config"])
        if steps is not None:
            config.steps = steps
        trainer = cls.__new__(cls)
        trainer.config, trainer.out, trainer.progress = config, Path(run_dir), progress
        trainer.scenario = scenario_from_dict(saved["scenario"], source=f"{run_dir} (checkpoint)")
        trainer.device = resolve_device(config.device)
        trainer.sac_config = config_from_dict(saved["sac"]["config"])
        trainer.predictor = None
        if saved["predictor"] is not None:
            from .predictor import EvePredictor

            trainer.predictor = EvePredictor.from_config(saved["predictor"]["config"], saved["predictor"]["state_dict"])
        torch.manual_seed(config.seed + saved["env_steps"])
        torch.set_num_threads(config.threads)
        trainer._setup()
        trainer.agent.load_checkpoint_state(saved["sac"])
        for k, n in trainer.normalisers.items():
            n.load_state_dict(saved["normalisers"][k])
        trainer.env_steps, trainer.episodes = saved["env_steps"], saved["episodes"]
        trainer.recent = {"reward": [], "secrecy": []}
        return trainer

    def save(self):
        if self.out is not None:
            save_checkpoint(self.out / CHECKPOINT_NAME, self.checkpoint())

    # --- the loop -----------------------------------------------------------------
    def policy(self, deterministic=True):
        return LearnedPolicy(self.agent, self.inputs, self.normalisers, deterministic, name=self.config.algo)

    def evaluate(self, episodes=None, seed=None):
        c = self.config
        return evaluate(self.scenario, self.policy(), episodes or c.eval_episodes,
                        c.eval_seed if seed is None else seed, progress=False)

    def train(self):
        """Run to `config.steps` env steps; returns the final evaluation (SPEC 12's shape)."""
        c = self.config
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            (self.out / "config.json").write_text(json.dumps(
                {"train": asdict(c), "sac": asdict(self.sac_config), "scenario": self.scenario.to_dict()}, indent=2))
        # a resumed run draws fresh episodes: its copies are seeded past the steps already taken
        sim = BatchedSimulator(self.scenario, c.envs, seed=c.seed + self.env_steps)
        raw = self.inputs.batch(*sim.reset())
        rng = np.random.default_rng(c.seed + self.env_steps)
        episode_reward = np.zeros(c.envs)
        episode_secrecy = np.zeros(c.envs)
        history_pool = _HistoryPool(20_000)
        stats, last_eval, started = {}, None, time.perf_counter()
        updates_done = int(max(0, self.env_steps - c.learning_starts) * c.updates_per_step)
        next_eval = (self.env_steps // c.eval_every + 1) * c.eval_every
        next_finetune = (self.env_steps // c.predictor_finetune_every + 1) * c.predictor_finetune_every
        bar = tqdm(total=c.steps, initial=self.env_steps, unit="step", desc=f"{c.algo} on {self.scenario.name}",
                   disable=not self.progress, dynamic_ncols=True)
        while self.env_steps < c.steps:
            for k, v in raw.items():
                self.normalisers[k].update(v)
            if self.env_steps < c.learning_starts:
                action = rng.uniform(-1.0, 1.0, (c.envs, self.agent.action_dim))
            else:
                action = self.agent.act(self._normalised(raw), deterministic=False).cpu().numpy()
            result = sim.step(action.reshape(c.envs, -1, 4))
            done = result.truncated.copy()
            next_raw = self.inputs.batch(sim.obs_alice, sim.obs_bobs, sim.state)
            if done.any():  # the next state of a finished episode is its last slot's, not the new episode's
                final = self.inputs.batch(result.final_obs_alice, result.final_obs_bobs, result.final_state)
                stored_next = {k: np.where(done[:, None], final[k], v) for k, v in next_raw.items()}
            else:
                stored_next = next_raw
            self.buffer.add(raw, action, sim.reward, stored_next, done)
            if self.predictor is not None:
                history_pool.add(sim.eve_hist, sim.eve_pos)
            episode_reward += sim.reward
            episode_secrecy += sim.secrecy
            for i in np.flatnonzero(done):
                self._finish_episode(episode_reward[i], episode_secrecy[i])
            episode_reward[done] = 0.0
            episode_secrecy[done] = 0.0
            raw = next_raw
            self.env_steps += c.envs
            bar.update(c.envs)

            due = int(max(0, self.env_steps - c.learning_starts) * c.updates_per_step) - updates_done
            for _ in range(due):
                stats = self.agent.update(self._sample())
            updates_done += max(due, 0)
            if self.predictor is not None and self.env_steps >= next_finetune:
                from .predictor import fine_tune

                stats["predictor_loss"] = fine_tune(self.predictor, *history_pool.arrays())
                next_finetune += c.predictor_finetune_every
            if self.env_steps >= next_eval or self.env_steps >= c.steps:
                last_eval = self.evaluate()
                self._log(stats, last_eval, time.perf_counter() - started)
                self.save()
                next_eval += c.eval_every
            bar.set_postfix(self._postfix(last_eval), refresh=False)
        bar.close()
        if last_eval is None:
            last_eval = self.evaluate()
        if self.out is not None:
            (self.out / "eval.json").write_text(json.dumps(last_eval, indent=2))
        return last_eval

    def _normalised(self, raw):
        return {k: self.normalisers[k](torch.as_tensor(v, device=self.agent.device)) for k, v in raw.items()}

    def _sample(self):
        batch = self.buffer.sample(self.sac_config.batch_size)
        for k, normaliser in self.normalisers.items():
            batch[k] = normaliser(batch[k])
            batch[f"next_{k}"] = normaliser(batch[f"next_{k}"])
        return batch

    def _finish_episode(self, reward, secrecy):
        self.episodes += 1
        for key, value in (("reward", reward), ("secrecy", secrecy)):
            self.recent[key] = (self.recent[key] + [float(value)])[-20:]

    def _postfix(self, last_eval):
        post = {}
        if self.recent["reward"]:
            post["reward"] = f"{np.mean(self.recent['reward']):.1f}"
            post["secrecy"] = f"{np.mean(self.recent['secrecy']):.1f} bit/s/Hz"
        if last_eval is not None:
            post["eval_reward"] = f"{last_eval['metrics']['total_reward']['mean']:.1f}"
        return post

    def _log(self, stats, result, wall_s):
        if self.out is None:
            return
        line = {"env_steps": self.env_steps, "updates": self.agent.updates, "episodes": self.episodes,
                "wall_s": round(wall_s, 2),
                "train": {"episode_reward": _mean(self.recent["reward"]),
                          "episode_secrecy_rate": _mean(self.recent["secrecy"]),
                          **{k: float(v) for k, v in stats.items()}},
                "eval": {k: v for k, v in result["metrics"].items()}}
        with open(self.out / "metrics.jsonl", "a") as f:
            f.write(json.dumps(line, allow_nan=False) + "\n")


def _mean(values):
    return float(np.mean(values)) if values else None


class _HistoryPool:
    """The latest Eve histories seen in training with the true positions, for fine-tuning the predictor."""

    def __init__(self, capacity):
        self.capacity, self.hist, self.target, self.size = capacity, deque(), deque(), 0

    def add(self, eve_hist, eve_pos):
        self.hist.append(eve_hist.reshape(-1, *eve_hist.shape[2:]).astype(np.float32))
        self.target.append(eve_pos.reshape(-1, 3).astype(np.float32))
        self.size += len(self.hist[-1])
        while self.size > self.capacity:
            self.size -= len(self.hist.popleft())
            self.target.popleft()

    def arrays(self):
        return np.concatenate(self.hist), np.concatenate(self.target)


def train(scenario, out=None, progress=True, sac_config=None, **config):
    """Train with `TrainConfig(**config)`; returns (trainer, final evaluation)."""
    trainer = Trainer(scenario, TrainConfig(**config), sac_config=sac_config, out=out, progress=progress)
    return trainer, trainer.train()


__all__ = ["ALGORITHMS", "ACTOR_LAYOUTS", "LearnedPolicy", "TrainConfig", "Trainer", "train"]


def evaluate_beside_baselines(scenario, trained_result, baselines=("random", "hover")):
    """[trained, random, hover] evaluations under the same protocol (episodes and seeds)."""
    from ..policies import make_policy

    out = [trained_result]
    for name in baselines:
        policy, run_on = make_policy(name, scenario, seed=trained_result["seed"])
        out.append(evaluate(run_on, policy, trained_result["episodes"], trained_result["seed"], progress=False))
    return out
