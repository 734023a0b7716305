"""The centralised trainer: many simulated episodes at once, one replay buffer, periodic evaluation.

Budgets are env steps summed over the copies stepped at once (SPEC 11):
``steps=50_000, envs=8`` is 50,000 env steps in all, and with
``updates_per_step=1`` as many gradient updates.  A run folder holds
``config.json``, ``metrics.jsonl`` (one line per evaluation), ``checkpoint.pt``
(the latest, written atomically; `marjam.learning.checkpoint`), beside it
``replay_buffer.safetensors`` (off-policy, while it fits `replay_save_mib`) and
``eval.json`` (the final evaluation).

**Resume is exact.**  A checkpoint holds everything the run continues from: the
networks and optimiser, the normalisers, the predictor and its history pool, every
random generator (torch's, the learner's, the replay sampler's, each copy's), the
copies' episodes in progress and the metrics lines so far.  A run stopped and
resumed writes the same ``metrics.jsonl`` (but its wall-clock ``wall_s``) and the
same ``eval.json`` as one that was never stopped.  Without the saved buffer (over
the cap, or lost) the resume is not exact, and says so; its updates wait until the
buffer again holds ``learning_starts`` transitions.  ``metrics.jsonl`` is rewritten
whole and atomically from the checkpoint's lines, so a crash at any point leaves no
line duplicated or missing.
Every algorithm of `marjam.learning.algorithms` runs through this one loop, on
the same budget, inputs and evaluation; how each learns from the transitions
is its learner's business (`marjam.learning.learners`).
"""

import dataclasses
import json
import time
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from tqdm import tqdm

from ..errors import InvalidInput
from ..evaluation import evaluate
from ..files import atomic_write, read_jsonl, read_tensors, write_json, write_tensors
from ..policies import Policy
from ..scenario import load_scenario, scenario_from_dict
from ..sim.layout import uav_names
from ..sim.simulator import BatchedSimulator
from ..validation import parse_config, setting
from .actors import ACTOR_LAYOUTS, actor_specs
from .algorithms import ALGORITHMS, algorithm, config_from_dict
from .checkpoint import (
    CHECKPOINT_NAME,
    FORMAT,
    REPLAY_NAME,
    load_training_checkpoint,
    save_checkpoint,
)
from .defaults import algo_config_for, resolve_train_config
from .inputs import NetworkInputs
from .learners import make_learner, normalise
from .normaliser import RunningNormaliser
from .replay import ReplayBuffer

AlgoName = Literal[tuple(ALGORITHMS)]
ActorLayout = Literal[tuple(ACTOR_LAYOUTS)]


@dataclass
class TrainConfig:
    """What a training run does; each algorithm's own hyper-parameters live in its config
    (`SACConfig`, `DDPGConfig`, `TD3Config`, `PPOConfig`)."""

    algo: AlgoName = "sac-cvae"
    """'sac-cvae', 'sac', 'ddpg', 'td3' or 'ppo' (`marjam.learning.algorithms`)."""
    steps: int = setting(50_000, ge=1)
    """Budget in env steps, summed over all copies."""
    envs: int = setting(8, ge=1, le=65_536)
    """Copies stepped at once (B)."""
    seed: int = setting(0, ge=0)
    """Seeds the copies (seed + i), the networks and the replay sampling."""
    actor: ActorLayout = "per-agent"
    """'per-agent' (each UAV's actor on its own observation) or 'joint' (one actor on the state)."""
    device: str = "cpu"
    """'cpu', 'cuda' or 'auto'."""
    threads: int = setting(1, ge=1, le=1024)
    """torch CPU threads.  One by default: the networks are small, and on a shared machine
    OpenMP's spinning threads turned a second process into a 30x slowdown here."""
    eval_every: int = setting(5_000, ge=1)
    """Evaluate (SPEC 12's protocol) and checkpoint every this many env steps (the paper: 80)."""
    eval_episodes: int = setting(10, ge=1, le=100_000)
    """Episodes per evaluation, seeds eval_seed ... eval_seed + eval_episodes - 1."""
    eval_seed: int = setting(2000, ge=0)
    """First seed of the periodic evaluations: validation seeds, never the test seeds."""
    test_seed: int = setting(1000, ge=0)
    """First seed of the final evaluation (the test seeds 1000-1009 of the evaluation protocol)."""
    learning_starts: int = setting(2_000, ge=0)
    """Off-policy: env steps of uniform random actions before the first update."""
    updates_per_step: float = setting(1.0, gt=0, le=1000)
    """Off-policy: gradient updates per env step."""
    buffer_size: int = setting(200_000, ge=1)
    """Off-policy: replay capacity in transitions."""
    predictor: bool | None = None
    """Replace each Eve's history by the LSTM's estimate (paper V-C); False keeps the full history.
    None: the algorithm's default, on for SAC-CVAE only (`marjam.learning.defaults`)."""
    budget_share: bool | None = None
    """Give each UAV its fair share of its power budget as an input (`marjam.learning.inputs`).
    None: on where the scenario's budget binds (N P_max > P_total), off elsewhere."""
    predictor_episodes: int = setting(200, ge=1)
    """Episodes of the scenario's own Eve patterns the predictor first trains on."""
    predictor_epochs: int = setting(30, ge=1)
    """Passes over those episodes' histories."""
    predictor_finetune_every: int = setting(10_000, ge=1)
    """Fine-tune the predictor on histories collected during training every this many env steps."""
    replay_save_mib: float = setting(1024.0, ge=0)
    """Off-policy: save the replay buffer beside each checkpoint while it takes at most this many
    MiB (0: never).  Only with it is a resumed run exact (`Trainer.resume`)."""


def resolve_device(name):
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise InvalidInput("--device cuda was asked for, but torch sees no CUDA device")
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
        config = parse_config(TrainConfig, asdict(config or TrainConfig()), "training config")
        self.config = config = resolve_train_config(config, self.scenario)
        self.algo_config = algo_config or algo_config_for(config.algo)
        self.device = resolve_device(config.device)
        self.out = Path(out) if out is not None else None
        self.progress = progress
        check_memory(self._buffer_bytes(), config, self.device)  # before minutes of predictor fitting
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
        self.metrics = []
        self.resume_note = None
        self._saved_progress = None
        self._setup()

    def _buffer_bytes(self):
        """The replay buffer's bytes at full capacity (0 for an on-policy algorithm)."""
        if algorithm(self.config.algo).agent_class.on_policy:
            return 0
        s, c = self.scenario, self.config
        dims = NetworkInputs(s, budget_share=c.budget_share).dims
        if c.predictor:  # each Eve's Z x 4 history becomes a 4-entry estimate
            dims = {k: d - s.n_eves * (s.observation.history - 1) * 4 for k, d in dims.items()}
        return ReplayBuffer.bytes_needed(c.buffer_size, dims, 4 * len(uav_names(s)))

    def _setup(self):
        self.inputs = build_inputs(self.scenario, self.predictor, self.config.budget_share)
        self.agent = build_agent(self.inputs, self.config, self.algo_config, self.device)
        model = sum(p.numel() * p.element_size() for p in self.agent.parameters())
        check_memory(self._buffer_bytes() + 4 * model, self.config, self.device)  # weights, grads, Adam's two
        self.normalisers = {k: RunningNormaliser(d) for k, d in self.inputs.dims.items()}
        self.learner = make_learner(self.agent, self.normalisers, self.inputs.dims, self.config, self.env_steps)

    # --- checkpoints ------------------------------------------------------------
    def checkpoint(self, progress=None):
        """The checkpoint's content; `progress` is the loop's state (`_progress`), None before it runs."""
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
            "recent": self.recent,
            "metrics": self.metrics,
            "progress": progress,
        }

    @classmethod
    def resume(cls, run_dir, steps=None, progress=True, expect=None):
        """Continue the run in `run_dir` from its latest checkpoint (to `steps` env steps in all).

        `expect` (what a command line gave beside ``--resume``, by flag: ``--algo``, ``--envs``, ...,
        ``--gamma``, and ``SCENARIO`` a `Scenario`) must agree with the run: a contradiction raises
        `InvalidInput` naming each flag, before anything is allocated or written.
        `resume_note` says when the resume cannot be exact (no saved replay buffer)."""
        saved = load_training_checkpoint(run_dir)
        source = f"{Path(run_dir) / CHECKPOINT_NAME} (train_config)"
        config = parse_config(TrainConfig, {"budget_share": False, **saved["train_config"]}, source)
        algo_config = config_from_dict(algorithm(config.algo).agent_class.config_class, saved["agent"]["config"],
                                       f"{Path(run_dir) / CHECKPOINT_NAME} (agent config)")
        scenario = scenario_from_dict(saved["scenario"], source=f"{run_dir} (checkpoint)")
        has = {**{f"--{k.replace('_', '-')}": v for k, v in asdict(config).items()},
               "--gamma": algo_config.gamma, "SCENARIO": scenario}
        contradictions = [f"{key} {_shown(value)} (the run has {_shown(has[key])})"
                          for key, value in (expect or {}).items() if value != has[key]]
        if contradictions:
            raise InvalidInput(f"{run_dir}: --resume continues the run as it was configured, and these "
                               f"contradict it: {'; '.join(contradictions)}. Drop them, or train a new run "
                               "into another --out")
        if steps is not None:
            config = dataclasses.replace(config, steps=steps)
        trainer = cls.__new__(cls)
        trainer.config, trainer.out, trainer.progress = config, Path(run_dir), progress
        trainer.scenario, trainer.algo_config = scenario, algo_config
        trainer.device = resolve_device(config.device)
        trainer.predictor = None
        if saved["predictor"] is not None:
            from .predictor import EvePredictor

            trainer.predictor = EvePredictor.from_config(saved["predictor"]["config"], saved["predictor"]["state_dict"])
        torch.manual_seed(config.seed + saved["env_steps"])  # a checkpoint without progress: fresh draws
        torch.set_num_threads(config.threads)
        trainer.env_steps, trainer.episodes = saved["env_steps"], saved["episodes"]
        trainer.recent = saved.get("recent") or {"reward": [], "secrecy": []}
        metrics = saved.get("metrics")
        if metrics is None:  # a format-2 checkpoint: its lines are in the folder's metrics.jsonl only
            path = Path(run_dir) / "metrics.jsonl"
            metrics = read_jsonl(path, "metrics file", required=("env_steps",)) if path.is_file() else []
        trainer.metrics = [line for line in metrics if line["env_steps"] <= trainer.env_steps]
        trainer._setup()
        trainer.agent.load_checkpoint_state(saved["agent"])
        for k, n in trainer.normalisers.items():
            n.load_state_dict(saved["normalisers"][k])
        trainer._saved_progress = saved.get("progress")
        trainer.resume_note = trainer._restore_buffer(saved)
        return trainer

    def _restore_buffer(self, saved):
        """Load the replay buffer saved with this checkpoint; None, or why the resume is not exact."""
        if self.learner.buffer is None:
            return None if self._saved_progress is not None else "its checkpoint predates exact resume"
        path = self.out / REPLAY_NAME
        reason = None
        if self._saved_progress is None:
            reason = "its checkpoint predates exact resume"
        elif not path.is_file():
            reason = (f"no {REPLAY_NAME} was saved (the buffer was over the --replay-save-mib cap of "
                      f"{self.config.replay_save_mib:g} MiB, or the file is gone)")
        else:
            replay = read_tensors(path, "replay buffer", self.agent.device)
            if replay["env_steps"] != self.env_steps:
                reason = (f"{path} is from env step {replay['env_steps']:,}, the checkpoint from "
                          f"{self.env_steps:,} (a crash between the two writes)")
            else:
                self.learner.buffer.load_state_dict(replay["buffer"])
                return None
        return (f"this resume is not exact: {reason}; the replay buffer starts empty and updates wait "
                f"until it holds {self.config.learning_starts:,} transitions again")

    def save(self, progress=None):
        """Checkpoint (the replay buffer first, beside it), then metrics.jsonl from its lines."""
        if self.out is None:
            return
        self._save_buffer()
        save_checkpoint(self.out / CHECKPOINT_NAME, self.checkpoint(progress))
        atomic_write(self.out / "metrics.jsonl", "".join(json_line(line) + "\n" for line in self.metrics))

    def _save_buffer(self):
        buffer, path = self.learner.buffer, self.out / REPLAY_NAME
        if buffer is None:
            return
        if buffer.nbytes > self.config.replay_save_mib * 2 ** 20:
            path.unlink(missing_ok=True)  # a stale buffer must not be taken for this checkpoint's
            return
        write_tensors(path, {"env_steps": self.env_steps, "buffer": buffer.state_dict()})

    # --- the loop -----------------------------------------------------------------
    def policy(self, deterministic=True):
        return LearnedPolicy(self.agent, self.inputs, self.normalisers, deterministic, name=self.config.algo)

    def evaluate(self, episodes=None, seed=None):
        c = self.config
        return evaluate(self.scenario, self.policy(), episodes or c.eval_episodes,
                        c.eval_seed if seed is None else seed, progress=False)

    def _start_loop(self):
        """The loop's state, fresh or restored exactly from the checkpoint resumed from; returns the
        current network inputs (saved too: the predictor may have been fine-tuned since they were made)."""
        c = self.config
        # a resume without saved progress draws fresh episodes: its copies seeded past the steps taken
        self.sim = BatchedSimulator(self.scenario, c.envs, seed=c.seed + self.env_steps)
        self.history_pool = _HistoryPool(20_000)
        self.stats, self.wall_s = {}, 0.0
        saved = self._saved_progress
        if saved is None:
            self.sim.reset()
            self.episode_reward, self.episode_secrecy = np.zeros(c.envs), np.zeros(c.envs)
            return self.inputs.batch(self.sim.obs_alice, self.sim.obs_bobs, self.sim.state)
        self.sim.load_state_dict(saved["sim"])
        self.episode_reward = np.asarray(saved["episode_reward"], dtype=np.float64).copy()
        self.episode_secrecy = np.asarray(saved["episode_secrecy"], dtype=np.float64).copy()
        self.history_pool.load_state_dict(saved["history_pool"])
        self.stats, self.wall_s = dict(saved["stats"]), float(saved["wall_s"])
        self.learner.load_state_dict(saved["learner"])
        torch.set_rng_state(saved["torch_rng"])
        return {k: np.asarray(v) for k, v in saved["raw"].items()}

    def _progress(self, raw, wall_s):
        return {"sim": self.sim.state_dict(), "raw": raw, "episode_reward": self.episode_reward,
                "episode_secrecy": self.episode_secrecy, "history_pool": self.history_pool.state_dict(),
                "stats": self.stats, "wall_s": wall_s, "learner": self.learner.state_dict(),
                "torch_rng": torch.get_rng_state()}

    def train(self):
        """Run to `config.steps` env steps; returns the final evaluation on the test seeds
        (`test_seed` on, SPEC 12's shape).  The periodic evaluations in `metrics.jsonl` use the
        validation seeds (`eval_seed` on)."""
        c = self.config
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            write_json(self.out / "config.json", {"train": asdict(c), "algorithm": asdict(self.algo_config),
                                                  "scenario": self.scenario.to_dict()})
        raw = self._start_loop()
        sim, started = self.sim, time.perf_counter() - self.wall_s
        last_eval = None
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
                self.history_pool.add(sim.eve_hist, sim.eve_pos)
            self.episode_reward += sim.reward
            self.episode_secrecy += sim.secrecy
            for i in np.flatnonzero(done):
                self._finish_episode(self.episode_reward[i], self.episode_secrecy[i])
            self.episode_reward[done] = 0.0
            self.episode_secrecy[done] = 0.0
            raw = next_raw
            self.env_steps += c.envs
            bar.update(c.envs)

            self.stats = self.learner.learn(self.env_steps) or self.stats
            if self.predictor is not None and self.env_steps >= next_finetune:
                from .predictor import fine_tune

                self.stats["predictor_loss"] = fine_tune(self.predictor, *self.history_pool.arrays())
                next_finetune += c.predictor_finetune_every
            if self.env_steps >= next_eval or self.env_steps >= c.steps:
                last_eval = self.evaluate()
                wall_s = time.perf_counter() - started
                self.metrics.append(self._metrics_line(last_eval, wall_s))
                self.save(self._progress(raw, wall_s))
                next_eval += c.eval_every
            bar.set_postfix(self._postfix(last_eval), refresh=False)
        bar.close()
        final = self.evaluate(seed=c.test_seed)
        if self.out is not None:
            write_json(self.out / "eval.json", final)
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

    def _metrics_line(self, result, wall_s):
        return {"env_steps": self.env_steps, "updates": self.agent.updates, "episodes": self.episodes,
                "wall_s": round(wall_s, 2),
                "train": {"episode_reward": _mean(self.recent["reward"]),
                          "episode_secrecy_rate": _mean(self.recent["secrecy"]),
                          **{k: float(v) for k, v in self.stats.items()}},
                "eval": {k: v for k, v in result["metrics"].items()}}


def _shown(value):
    from ..scenario import Scenario

    return f"{value.name!r} (as changed)" if isinstance(value, Scenario) else repr(value)


def json_line(line):
    """One metrics.jsonl line (no NaN or infinity: JSON has none)."""
    return json.dumps(line, allow_nan=False)


def available_memory(device):
    """Bytes free for a new allocation on `device`: the GPU's free memory, or the machine's available RAM."""
    if torch.device(device).type == "cuda":
        return torch.cuda.mem_get_info(torch.device(device))[0]
    import psutil

    return psutil.virtual_memory().available


def check_memory(needed, config, device):
    """Refuse (`InvalidInput`) a run whose replay buffer and networks would not fit in memory."""
    free = available_memory(device)
    if needed <= 0.9 * free:
        return
    per = needed / config.buffer_size
    fits = int(0.9 * free / per) if per else 0
    raise InvalidInput(f"training needs about {needed / 2 ** 30:.1f} GiB (mostly the replay buffer of "
                       f"{config.buffer_size:,} transitions), but {device} has {free / 2 ** 30:.1f} GiB available: "
                       f"lower it with --buffer-size (about {fits:,} transitions fit), or free memory")


def _mean(values):
    return float(np.mean(values)) if values else None


class _HistoryPool:
    """The latest Eve histories seen in training with the true positions, for fine-tuning the predictor."""

    def __init__(self, capacity):
        self.capacity, self.hist, self.target, self.size = capacity, deque(), deque(), 0

    def state_dict(self):
        return {"hist": list(self.hist), "target": list(self.target), "size": self.size}

    def load_state_dict(self, state):
        self.hist = deque(np.asarray(h) for h in state["hist"])
        self.target = deque(np.asarray(t) for t in state["target"])
        self.size = int(state["size"])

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
