"""The centralised trainer: many simulated episodes at once, one replay buffer, periodic evaluation.

Budgets are env steps summed over the copies stepped at once (SPEC 11):
``steps=50_000, envs=8`` is 50,000 env steps in all, and with
``updates_per_step=1`` as many gradient updates.  A run folder holds
``config.json``, ``metrics.jsonl`` (one line per evaluation), ``checkpoint.pt``
(the latest, written atomically; `marjam.learning.checkpoint`), beside it
``replay_buffer.safetensors`` (off-policy, while it fits `replay_save_mib`),
``eval.json`` (the final evaluation) and ``tensorboard/`` (the curves as a TensorBoard log, where
the `tensorboard` package is installed: `marjam.learning.callbacks.TensorBoardLog`).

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
is its learner's business (`marjam.learning.learners`), and the periodic side
jobs (evaluation and checkpoint, the predictor's fine-tuning, the progress bar)
are the callbacks' (`marjam.learning.callbacks`).  A fresh run, a resumed one
and a loaded policy are built by one constructor, `Trained.build`
(`marjam.learning.trained`).
"""

import copy
import dataclasses
import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from ..errors import InvalidInput
from ..evaluation import evaluate
from ..files import atomic_write, read_jsonl, read_tensors, write_json, write_tensors
from ..policies import make_policy
from ..scenario import Scenario, load_scenario
from ..sim.layout import uav_names
from ..sim.simulator import BatchedSimulator
from ..validation import parse_config, shown
from .actors import ACTOR_LAYOUTS
from .algorithms import ALGORITHMS, algorithm
from .callbacks import TENSORBOARD_FOLDER, EvaluateAndCheckpoint, FineTunePredictor, ProgressBar, TensorBoardLog
from .checkpoint import (
    BEST_NAME,
    CHECKPOINT_NAME,
    FORMAT,
    REPLAY_NAME,
    load_training_checkpoint,
    save_checkpoint,
)
from .config import TrainConfig, resolve_device
from .defaults import algo_config_for, resolve_train_config
from .inputs import NetworkInputs
from .learners import make_learner
from .replay import ReplayBuffer
from .trained import LearnedPolicy, Trained


PREDICTOR_CACHE = ".predictors"
"""Beside a run folder: the predictors fitted for its runs and its siblings' (`cached_predictor`)."""


class Trainer:
    """Trains any algorithm of `ALGORITHMS` centrally on a scenario; see the module docstring
    for the run folder.  `algo_config` defaults to the algorithm's own defaults.  `model` (a
    `Trained`) and `resumed` (the step count, metrics and loop state of its checkpoint) are what
    `resume` passes to continue a run rather than start one.  `tensorboard`: write the run's
    TensorBoard log into its folder (`TensorBoardLog`)."""

    def __init__(self, scenario, config=None, algo_config=None, out=None, progress=True, model=None, resumed=None,
                 tensorboard=True):
        self._born = time.perf_counter()  # a fresh run's clock includes the predictor's fitting
        self.out = Path(out) if out is not None else None
        self.progress_bar, self.tensorboard = progress, tensorboard
        if model is None:
            self.scenario = load_scenario(scenario)
            config = parse_config(TrainConfig, asdict(config or TrainConfig()), "training config")
            self.config = config = resolve_train_config(config, self.scenario)
            self.algo_config = algo_config or algo_config_for(config.algo)
            check_memory(self._buffer_bytes(), config, resolve_device(config.device))  # before the predictor's fitting
            torch.manual_seed(config.seed)
            torch.set_num_threads(config.threads)
            predictor = None
            if config.predictor:
                from .predictor import (
                    cached_predictor,  # the LSTM's fitting, only for runs that use it
                )

                # fitted once per scenario content, shared by the runs beside this one (a seed grid)
                cache = self.out.parent / PREDICTOR_CACHE if self.out is not None else None
                predictor = cached_predictor(self.scenario, episodes=config.predictor_episodes,
                                             epochs=config.predictor_epochs, cache=cache, threads=config.threads)
            model = Trained.build(self.scenario, config, self.algo_config, predictor, resolve_device(config.device))
        self.model = model
        self.scenario, self.config, self.algo_config = model.scenario, model.config, model.algo_config
        self.agent, self.normalisers, self.predictor = model.agent, model.normalisers, model.predictor
        self.device, self.inputs = model.agent.device, model.inputs()
        resumed = resumed or {}
        self.env_steps, self.episodes = resumed.get("env_steps", 0), resumed.get("episodes", 0)
        self.recent = resumed.get("recent") or {"reward": [], "secrecy": []}
        self.metrics = resumed.get("metrics", [])
        self._saved_progress = resumed.get("progress")
        weights = sum(p.numel() * p.element_size() for p in self.agent.parameters())
        check_memory(self._buffer_bytes() + 4 * weights, self.config, self.device)  # weights, grads, Adam's two
        self.learner = make_learner(self.agent, self.normalisers, self.inputs.dims, self.config, self.env_steps)
        self.resume_note = None
        self.stats, self.wall_s, self.eval_s = {}, 0.0, 0.0
        self.best_model = None
        """The checkpoint content of the best model kept (`keep_best`), in memory."""
        self.ends_with = None
        """The env step of the policy the run ends with (`TrainConfig.final_policy`)."""

    def _buffer_bytes(self):
        """The replay buffer's bytes at full capacity (0 for an on-policy algorithm)."""
        if algorithm(self.config.algo).agent_class.on_policy:
            return 0
        s, c = self.scenario, self.config
        dims = NetworkInputs(s, budget_share=c.budget_share).dims
        if c.predictor:  # each Eve's Z x 4 history becomes a 4-entry estimate
            dims = {k: d - s.n_eves * (s.observation.history - 1) * 4 for k, d in dims.items()}
        return ReplayBuffer.bytes_needed(c.buffer_size, dims, 4 * len(uav_names(s)))

    # --- checkpoints ------------------------------------------------------------
    def checkpoint(self, progress=None):
        """The checkpoint's content; `progress` is the loop's state (`progress()`), None before it runs."""
        return {**self._model_checkpoint(), "metrics": self.metrics, "progress": progress}

    def _model_checkpoint(self):
        """The model's part of a checkpoint, with the step it is at: ``best.pt``'s content."""
        return {**self.model.checkpoint(), "format": FORMAT, "env_steps": self.env_steps,
                "episodes": self.episodes, "recent": self.recent}

    @classmethod
    def resume(cls, run_dir, steps=None, progress=True, expect=None, device=None, tensorboard=True):
        """Continue the run in `run_dir` from its latest checkpoint (to `steps` env steps in all),
        on `device` if given (else the run's own), its TensorBoard log too (`tensorboard`).

        `expect` (what a command line gave beside ``--resume``, by flag: ``--algo``, ``--envs``, ...,
        ``--gamma``, and ``SCENARIO`` a `Scenario`) must agree with the run: a contradiction raises
        `InvalidInput` naming each flag, before anything is allocated or written.
        `resume_note` says when the resume cannot be exact (no saved replay buffer)."""
        saved = load_training_checkpoint(run_dir)
        config, algo_config, scenario = Trained.configs(saved, Path(run_dir) / CHECKPOINT_NAME)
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
        if device is not None:
            config = dataclasses.replace(config, device=device)
        torch.manual_seed(config.seed + saved["env_steps"])  # a checkpoint without progress: fresh draws
        torch.set_num_threads(config.threads)
        metrics = saved.get("metrics")
        if metrics is None:  # a format-2 checkpoint: its lines are in the folder's metrics.jsonl only
            path = Path(run_dir) / "metrics.jsonl"
            metrics = read_jsonl(path, "metrics file", required=("env_steps",)) if path.is_file() else []
        model = Trained.from_checkpoint(saved, Path(run_dir) / CHECKPOINT_NAME, resolve_device(config.device),
                                        configs=(config, algo_config, scenario))
        trainer = cls(scenario, out=run_dir, progress=progress, model=model, tensorboard=tensorboard, resumed={
            "env_steps": saved["env_steps"], "episodes": saved["episodes"], "recent": saved.get("recent"),
            "metrics": [line for line in metrics if line["env_steps"] <= saved["env_steps"]],
            "progress": saved.get("progress")})
        trainer.resume_note = trainer._restore_buffer()
        return trainer

    def _restore_buffer(self):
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

    def _callbacks(self):
        evaluations = EvaluateAndCheckpoint(self.config.eval_every)
        fine_tuning = [FineTunePredictor(self.config.predictor_finetune_every)] if self.predictor is not None else []
        # ten points of the learner's statistics per evaluation interval
        board = ([TensorBoardLog(self.out / TENSORBOARD_FOLDER, max(1, self.config.eval_every // 10))]
                 if self.tensorboard and self.out is not None else [])
        return fine_tuning + [evaluations, ProgressBar(evaluations, self.progress_bar)] + board

    def _start(self):
        """The copies, fresh or restored exactly from the checkpoint resumed from; returns the
        current network inputs (saved too: the predictor may have been fine-tuned since they were made)."""
        c = self.config
        # a resume without saved progress draws fresh episodes: its copies seeded past the steps taken
        self.sim = BatchedSimulator(self.scenario, c.envs, seed=c.seed + self.env_steps, parallel=False)
        saved = self._saved_progress
        if saved is None:
            self._clock_origin = self._born
            self.sim.reset()
            self.episode_reward, self.episode_secrecy = np.zeros(c.envs), np.zeros(c.envs)
            return self.inputs.batch(self.sim.obs_alice, self.sim.obs_bobs, self.sim.state)
        self.sim.load_state_dict(saved["sim"])
        self.episode_reward = np.asarray(saved["episode_reward"], dtype=np.float64).copy()
        self.episode_secrecy = np.asarray(saved["episode_secrecy"], dtype=np.float64).copy()
        self.stats, self.wall_s = dict(saved["stats"]), float(saved["wall_s"])
        self.eval_s = float(saved.get("eval_s", 0.0))
        self._clock_origin = time.perf_counter() - self.wall_s
        self.learner.load_state_dict(saved["learner"])
        for callback in self.callbacks:
            callback.load_state_dict(saved["callbacks"].get(type(callback).__name__, {}))
        torch.set_rng_state(saved["torch_rng"])
        if self.device.type == "cuda" and saved.get("cuda_rng") is not None:
            torch.cuda.set_rng_state(saved["cuda_rng"], self.device)
        return {k: np.asarray(v) for k, v in saved["raw"].items()}

    def progress(self):
        """The loop's state at this step: what `resume` continues exactly from."""
        return {"sim": self.sim.state_dict(), "raw": self.raw, "episode_reward": self.episode_reward,
                "episode_secrecy": self.episode_secrecy, "stats": self.stats, "wall_s": self.wall_s, "eval_s": self.eval_s,
                "learner": self.learner.state_dict(), "torch_rng": torch.get_rng_state(),
                "cuda_rng": torch.cuda.get_rng_state(self.device) if self.device.type == "cuda" else None,
                "callbacks": {type(cb).__name__: cb.state_dict() for cb in self.callbacks}}

    def train(self, callbacks=()):
        """Run to `config.steps` env steps; returns the final evaluation on the test seeds
        (`test_seed` on, SPEC 12's shape).  The periodic evaluations in `metrics.jsonl` use the
        validation seeds (`eval_seed` on).  `callbacks` (`marjam.learning.callbacks.Callback`s) are
        called after the trainer's own, in order; one that sets ``trainer.stop_requested`` ends the
        run after this step (as an SB3 callback returning False), with its closing evaluations."""
        c = self.config
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            write_json(self.out / "config.json", {"train": asdict(c), "algorithm": asdict(self.algo_config),
                                                  "scenario": self.scenario.to_dict()})
        self.callbacks = self._callbacks() + list(callbacks)
        self.raw = self._start()
        for callback in self.callbacks:
            callback.on_start(self)
        self.stop_requested = False
        while self.env_steps < c.steps and not self.stop_requested:
            self.raw = self._step(self.raw)
            self.env_steps += c.envs
            self.stats = self.learner.learn(self.env_steps) or self.stats
            for callback in self.callbacks:
                callback.on_step(self)
        self.ends_with = self.env_steps
        for callback in self.callbacks:
            callback.on_end(self)
        final = {**self.evaluate(seed=c.test_seed), "policy_env_steps": self.ends_with}
        if self.out is not None:
            write_json(self.out / "eval.json", final)
        return final

    def _step(self, raw):
        """One slot of every copy: act on `raw`, store the transitions, count finished episodes;
        returns the next inputs."""
        for k, v in raw.items():
            self.normalisers[k].update(v)
        action = self.learner.explore(raw, self.env_steps)
        sim = self.sim
        result = sim.step(action.reshape(self.config.envs, -1, 4))
        done = result.truncated.copy()
        next_raw = self.inputs.batch(sim.obs_alice, sim.obs_bobs, sim.state)
        stored_next = next_raw
        if done.any():  # the next state of a finished episode is its last slot's, not the new episode's
            final = self.inputs.batch(result.final_obs_alice, result.final_obs_bobs, result.final_state)
            stored_next = {k: np.where(done[:, None], final[k], v) for k, v in next_raw.items()}
        self.learner.record(raw, action, sim.reward, stored_next, done)
        self.episode_reward += sim.reward
        self.episode_secrecy += sim.secrecy
        for i in np.flatnonzero(done):
            self.episodes += 1
            for key, total in (("reward", self.episode_reward), ("secrecy", self.episode_secrecy)):
                self.recent[key] = (self.recent[key] + [float(total[i])])[-20:]
        self.episode_reward[done] = 0.0
        self.episode_secrecy[done] = 0.0
        return next_raw

    def clock(self):
        """Seconds of this run so far: from the trainer's construction (a fresh run's predictor
        fitting included), summed over its resumes."""
        return time.perf_counter() - self._clock_origin

    def keep_best(self):
        """Keep the model as it is now as the run's best: in memory, and as ``best.pt``."""
        self.best_model = copy.deepcopy(self._model_checkpoint())
        if self.out is not None:
            save_checkpoint(self.out / BEST_NAME, self.best_model)

    def restore_best(self):
        """Put the best model kept (`keep_best`; after a resume, the run folder's ``best.pt``) in place."""
        saved = self.best_model if self.best_model is not None else load_training_checkpoint(self.out / BEST_NAME)
        self.model.restore(saved)

    def metrics_line(self, result):
        """The metrics.jsonl line of an evaluation `result` at this step."""
        return {"env_steps": self.env_steps, "updates": self.agent.updates, "episodes": self.episodes,
                "wall_s": round(self.wall_s, 2), "eval_s": round(self.eval_s, 2),
                "train": {"episode_reward": _mean(self.recent["reward"]),
                          "episode_secrecy_rate": _mean(self.recent["secrecy"]),
                          **{k: float(v) for k, v in self.stats.items()}},
                "eval": {k: v for k, v in result["metrics"].items()}}


def _shown(value):
    return f"{value.name!r} (as changed)" if isinstance(value, Scenario) else shown(value)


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


def train(scenario, out=None, progress=True, algo_config=None, **config):
    """Train with `TrainConfig(**config)`; returns (trainer, final evaluation)."""
    trainer = Trainer(scenario, TrainConfig(**config), algo_config=algo_config, out=out, progress=progress)
    return trainer, trainer.train()


__all__ = ["ALGORITHMS", "ACTOR_LAYOUTS", "LearnedPolicy", "TrainConfig", "Trainer", "train"]


def evaluate_beside_baselines(scenario, trained_result, baselines=("random", "hover")):
    """[trained, random, hover] evaluations under the same protocol (episodes and seeds)."""
    out = [trained_result]
    for name in baselines:
        policy, run_on = make_policy(name, scenario, seed=trained_result["seed"])
        out.append(evaluate(run_on, policy, trained_result["episodes"], trained_result["seed"], progress=False))
    return out
