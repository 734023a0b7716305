"""The centralised trainer: many simulated episodes at once, one replay buffer, periodic evaluation.

Budgets are env steps summed over the copies stepped at once (SPEC 11):
``steps=50_000, envs=8`` is 50,000 env steps in all, and with
``updates_per_step=1`` as many gradient updates.  A run folder holds
``config.json``, ``metrics.jsonl`` (one line per evaluation), ``checkpoint.pt``
(the latest, written atomically) and ``eval.json`` (the final evaluation).
Every algorithm of `marjam.learning.algorithms` runs through this one loop, on
the same budget, inputs and evaluation; how each learns from the transitions
is its learner's business (`marjam.learning.learners`).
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
from .actors import ACTOR_LAYOUTS, actor_specs
from .algorithms import ALGORITHMS, algorithm, config_from_dict
from .defaults import algo_config_for, resolve_train_config
from .checkpoint import CHECKPOINT_NAME, FORMAT, load_training_checkpoint, save_checkpoint
from .inputs import NetworkInputs
from .learners import make_learner, normalise
from .normaliser import RunningNormaliser


@dataclass
class TrainConfig:
    """What a training run does; each algorithm's own hyper-parameters live in its config
    (`SACConfig`, `DDPGConfig`, `TD3Config`, `PPOConfig`)."""

    algo: str = "sac-cvae"
    """'sac-cvae', 'sac', 'ddpg', 'td3' or 'ppo' (`marjam.learning.algorithms`)."""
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
    eval_seed: int = 2000
    """First seed of the periodic evaluations: validation seeds, never the test seeds."""
    test_seed: int = 1000
    """First seed of the final evaluation (the test seeds 1000-1009 of the evaluation protocol)."""
    learning_starts: int = 2_000
    """Off-policy: env steps of uniform random actions before the first update."""
    updates_per_step: float = 1.0
    """Off-policy: gradient updates per env step."""
    buffer_size: int = 200_000
    """Off-policy: replay capacity in transitions."""
    predictor: bool | None = None
    """Replace each Eve's history by the LSTM's estimate (paper V-C); False keeps the full history.
    None: the algorithm's default, on for SAC-CVAE only (`marjam.learning.defaults`)."""
    budget_share: bool | None = None
    """Give each UAV its fair share of its power budget as an input (`marjam.learning.inputs`).
    None: on where the scenario's budget binds (N P_max > P_total), off elsewhere."""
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
        action = self.agent.act(normalise(self.normalisers, raw, self.agent.device), self.deterministic)
        return action.cpu().numpy().astype(np.float64).reshape(len(obs_alice), -1, 4)

    def eve_estimate(self, eve_hist):
        transform = self.inputs.transform
        if transform is None:
            return None
        return transform.estimates(eve_hist).reshape(len(eve_hist), -1, 4)[..., :3].astype(np.float64)


def build_agent(inputs, config, algo_config, device):
    specs = actor_specs(config.actor, inputs.dims, inputs.agents)
    return algorithm(config.algo).build(inputs.dims["state"], specs, algo_config, device)


def build_inputs(scenario, predictor, budget_share=False):
    if predictor is None:
        return NetworkInputs(scenario, budget_share=budget_share)
    from .predictor import EveEstimateTransform

    return NetworkInputs(scenario, EveEstimateTransform(scenario, predictor), budget_share=budget_share)


class Trainer:
    """Trains any algorithm of `ALGORITHMS` centrally on a scenario; see the module docstring
    for the run folder.  `algo_config` defaults to the algorithm's own defaults."""

    def __init__(self, scenario, config=None, algo_config=None, out=None, progress=True):
        self.scenario = load_scenario(scenario)
        self.config = config = resolve_train_config(config or TrainConfig(), self.scenario)
        self.algo_config = algo_config or algo_config_for(config.algo)
        if config.actor not in ACTOR_LAYOUTS:
            raise ValueError(f"actor must be one of {ACTOR_LAYOUTS}, got {config.actor!r}")
        if config.steps < 1 or config.envs < 1 or config.eval_every < 1:
            raise ValueError("steps, envs and eval_every must be at least 1")
        self.device = resolve_device(config.device)
        self.out = Path(out) if out is not None else None
        self.progress = progress
        torch.manual_seed(config.seed)
        torch.set_num_threads(config.threads)
        self.predictor = None
        if config.predictor:
            from .predictor import train_predictor

            self.predictor = train_predictor(self.scenario, episodes=config.predictor_episodes,
                                             epochs=config.predictor_epochs, seed=config.seed)
        self.env_steps = 0
        self.episodes = 0
        self.recent = {"reward": [], "secrecy": []}
        self._setup()

    def _setup(self):
        self.inputs = build_inputs(self.scenario, self.predictor, self.config.budget_share)
        self.agent = build_agent(self.inputs, self.config, self.algo_config, self.device)
        self.normalisers = {k: RunningNormaliser(d) for k, d in self.inputs.dims.items()}
        self.learner = make_learner(self.agent, self.normalisers, self.inputs.dims, self.config, self.env_steps)

    # --- checkpoints ------------------------------------------------------------
    def checkpoint(self):
        predictor = None
        if self.predictor is not None:
            predictor = {"config": self.predictor.config(), "state_dict": self.predictor.state_dict()}
        return {
            "format": FORMAT,
            "train_config": asdict(self.config),
            "agent": self.agent.checkpoint_state(),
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
        saved = load_training_checkpoint(run_dir)
        config = TrainConfig(**{"budget_share": False, **saved["train_config"]})  # older checkpoints lack it
        if steps is not None:
            config.steps = steps
        trainer = cls.__new__(cls)
        trainer.config, trainer.out, trainer.progress = config, Path(run_dir), progress
        trainer.scenario = scenario_from_dict(saved["scenario"], source=f"{run_dir} (checkpoint)")
        trainer.device = resolve_device(config.device)
        trainer.algo_config = config_from_dict(algorithm(config.algo).agent_class.config_class,
                                               saved["agent"]["config"])
        trainer.predictor = None
        if saved["predictor"] is not None:
            from .predictor import EvePredictor

            trainer.predictor = EvePredictor.from_config(saved["predictor"]["config"], saved["predictor"]["state_dict"])
        torch.manual_seed(config.seed + saved["env_steps"])
        torch.set_num_threads(config.threads)
        trainer.env_steps, trainer.episodes = saved["env_steps"], saved["episodes"]
        trainer.recent = {"reward": [], "secrecy": []}
        trainer._setup()
        trainer.agent.load_checkpoint_state(saved["agent"])
        for k, n in trainer.normalisers.items():
            n.load_state_dict(saved["normalisers"][k])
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
        """Run to `config.steps` env steps; returns the final evaluation on the test seeds
        (`test_seed` on, SPEC 12's shape).  The periodic evaluations in `metrics.jsonl` use the
        validation seeds (`eval_seed` on)."""
        c = self.config
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            (self.out / "config.json").write_text(json.dumps(
                {"train": asdict(c), "algorithm": asdict(self.algo_config), "scenario": self.scenario.to_dict()}, indent=2))
        # a resumed run draws fresh episodes: its copies are seeded past the steps already taken
        sim = BatchedSimulator(self.scenario, c.envs, seed=c.seed + self.env_steps)
        raw = self.inputs.batch(*sim.reset())
        episode_reward = np.zeros(c.envs)
        episode_secrecy = np.zeros(c.envs)
        history_pool = _HistoryPool(20_000)
        stats, last_eval, started = {}, None, time.perf_counter()
        next_eval = (self.env_steps // c.eval_every + 1) * c.eval_every
        next_finetune = (self.env_steps // c.predictor_finetune_every + 1) * c.predictor_finetune_every
        bar = tqdm(total=c.steps, initial=self.env_steps, unit="step", desc=f"{c.algo} on {self.scenario.name}",
                   disable=not self.progress, dynamic_ncols=True)
        while self.env_steps < c.steps:
            for k, v in raw.items():
                self.normalisers[k].update(v)
            action = self.learner.explore(raw, self.env_steps)
            result = sim.step(action.reshape(c.envs, -1, 4))
            done = result.truncated.copy()
            next_raw = self.inputs.batch(sim.obs_alice, sim.obs_bobs, sim.state)
            if done.any():  # the next state of a finished episode is its last slot's, not the new episode's
                final = self.inputs.batch(result.final_obs_alice, result.final_obs_bobs, result.final_state)
                stored_next = {k: np.where(done[:, None], final[k], v) for k, v in next_raw.items()}
            else:
                stored_next = next_raw
            self.learner.record(raw, action, sim.reward, stored_next, done)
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

            stats = self.learner.learn(self.env_steps) or stats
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
        final = self.evaluate(seed=c.test_seed)
        if self.out is not None:
            (self.out / "eval.json").write_text(json.dumps(final, indent=2))
        return final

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


def train(scenario, out=None, progress=True, algo_config=None, **config):
    """Train with `TrainConfig(**config)`; returns (trainer, final evaluation)."""
    trainer = Trainer(scenario, TrainConfig(**config), algo_config=algo_config, out=out, progress=progress)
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
