"""The centralised trainer: many simulated episodes at once, one replay buffer, periodic evaluation.

Budgets are env steps summed over the copies stepped at once (docs/MODEL.md, "Algorithms",
budgets and seeds): ``steps=50_000, envs=8`` is 50,000 env steps in all, and with
``updates_per_step=1`` as many gradient updates.  A run folder (`marjam.runs.folder`) holds
``config.json``, ``metrics.jsonl`` (one line per evaluation), ``checkpoint.pt``
(the latest, written atomically; `marjam.learning.checkpoint`), beside it
``replay_buffer.safetensors`` (off-policy, while it fits `replay_save_mib`), ``best.pt`` (the
best evaluation's model), ``eval.json`` (the final evaluation) and ``tensorboard/`` (the curves
as a TensorBoard log, where the `tensorboard` package is installed:
`marjam.learning.callbacks.TensorBoardLog`).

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
is its learner's business (`marjam.learning.learners`).  The loop's periodic work is its own:
the predictor's fine-tuning, the evaluations with their checkpoints, the best model kept and the
policy the run ends with.  Callbacks (`marjam.learning.callbacks`: the progress bar, the
TensorBoard log, a user's) only observe: they are handed each step, each evaluation's line and
the final evaluation, and may end the run early.  A fresh run, a resumed one and a loaded policy
are built by one constructor, `Trained.build` (`marjam.learning.trained`).
"""

import copy
import dataclasses
import sys
import time
import uuid
from collections import deque
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from ..errors import BadFile, InvalidInput
from ..evaluation import evaluate
from ..files import read_json, read_tensors, write_tensors
from ..policies import HeuristicPolicy, make_policy
from ..runs.folder import (
    BEST_NAME,
    CHECKPOINT_NAME,
    CONFIG_NAME,
    REPLAY_NAME,
    TENSORBOARD_FOLDER,
    TORCHRL_POLICY_NAME,
    final_evaluation,
    metrics_line,
    read_metrics,
    write_config,
    write_eval,
    write_metrics,
)
from ..runs.lock import folder_lock
from ..runs.settings import (
    BUFFER_MEMORY_SHARE,
    DEFAULT_BUFFER_SIZE,
    TrainConfig,
    flag,
    resolve_train_config,
)
from ..scenario import Scenario, load_scenario
from ..sim.layout import uav_names
from ..sim.simulator import BatchedSimulator
from ..validation import parse_config, shown
from .actors import ACTOR_LAYOUTS
from .algorithms import ALGORITHMS, algo_config_for, algorithm
from .callbacks import ProgressBar, RunStart, StepInfo, TensorBoardLog
from .checkpoint import FORMAT, load_training_checkpoint, save_checkpoint
from .device import resolve_device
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
    `resume` passes to continue a run rather than start one.  `progress`: show a progress bar;
    `tensorboard`: write the run's TensorBoard log into its folder (`TensorBoardLog`)."""

    def __init__(self, scenario, config=None, algo_config=None, out=None, progress=True, model=None, resumed=None,
                 tensorboard=True):
        self._born = time.perf_counter()  # a fresh run's clock includes the predictor's fitting
        self.out = Path(out) if out is not None else None
        self.progress_bar, self.tensorboard = progress, tensorboard
        if model is None:
            self.scenario = load_scenario(scenario)
            config = parse_config(TrainConfig, asdict(config or TrainConfig()), "training config")
            self.config = config = resolve_train_config(config, self.scenario)
            self.algo_config = algo_config or algo_config_for(config.algo, scenario=self.scenario)
            if config.buffer_size is None:
                self.config = config = self._fitted_buffer(config, progress)
            check_memory(self.buffer_bytes(), config, resolve_device(config.device))  # before the predictor's fitting
            torch.manual_seed(config.seed)
            torch.set_num_threads(config.threads)
            predictor = None
            if config.predictor:
                from .predictor import (
                    cached_predictor,  # the LSTM's fitting, only for runs that use it
                )

                # fitted once per scenario content, shared by the runs beside this one (a seed grid)
                cache = self.out.parent / PREDICTOR_CACHE if self.out is not None else None
                announce = (lambda line: print(line, file=sys.stderr, flush=True)) if progress else None
                predictor = cached_predictor(self.scenario, episodes=config.predictor_episodes,
                                             epochs=config.predictor_epochs, cache=cache, threads=config.threads,
                                             announce=announce)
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
        self._saved_run_id = resumed.get("run_id")
        self.resumed_at = resumed.get("env_steps")
        """The env step a resumed run continues from; None for a fresh run."""
        self.resumed_s = float(self._saved_progress["wall_s"]) if self._saved_progress else 0.0
        """The run's training clock at the checkpoint it continues from (s); 0 for a fresh run."""
        self.run_id = self._saved_run_id or uuid.uuid4().hex
        """The run's identity, drawn at its start (not from any seeded generator) and saved in its
        checkpoints and its replay buffer: a buffer is taken only for its own run's checkpoint."""
        weights = sum(p.numel() * p.element_size() for p in self.agent.parameters())
        check_memory(self.buffer_bytes() + 4 * weights, self.config, self.device)  # weights, grads, Adam's two
        self.learner = make_learner(self.agent, self.normalisers, self.inputs.dims, self.config, self.env_steps)
        self.demonstrator = HeuristicPolicy(self.scenario) if self.config.warmup == "heuristic" else None
        """The warm-up's controller (`TrainConfig.warmup`), or None for random warm-up actions."""
        self.resume_note = None
        self.stats, self.wall_s, self.eval_s = {}, 0.0, 0.0
        self.best_evaluation = None
        """{'env_steps', 'total_reward'} of the run's best evaluation so far (None before the first)."""
        self.best_model = None
        """The checkpoint content of the best model kept (`keep_best`), in memory."""
        self.eve_histories = EveHistories() if self.predictor is not None else None
        """What the predictor is fine-tuned on (`fine_tune_predictor`); None without a predictor."""
        self.ends_with = None
        """The env step of the policy the run ends with (`TrainConfig.final_policy`)."""

    def buffer_bytes(self, capacity=None):
        """The replay buffer's bytes at full capacity, or at `capacity` transitions (0 for an
        on-policy algorithm)."""
        if algorithm(self.config.algo).agent_class.on_policy:
            return 0
        s, c = self.scenario, self.config
        dims = NetworkInputs(s, budget_share=c.budget_share).dims
        if c.predictor:  # each Eve's Z x 4 history becomes a 4-entry estimate
            dims = {k: d - s.n_eves * (s.observation.history - 1) * 4 for k, d in dims.items()}
        return ReplayBuffer.bytes_needed(c.buffer_size if capacity is None else capacity, dims,
                                         4 * len(uav_names(s)))

    def _fitted_buffer(self, config, progress):
        """`config` with the default replay capacity: `DEFAULT_BUFFER_SIZE`, or what fits in
        `BUFFER_MEMORY_SHARE` of the memory available now if that is fewer (said on stderr)."""
        per = self.buffer_bytes(1)
        if per == 0:  # on-policy: no replay buffer
            return dataclasses.replace(config, buffer_size=DEFAULT_BUFFER_SIZE)
        free = available_memory(resolve_device(config.device))
        fits = int(BUFFER_MEMORY_SHARE * free // per)
        size = max(1, min(DEFAULT_BUFFER_SIZE, fits))
        if progress and size < DEFAULT_BUFFER_SIZE:
            print(f"replay buffer: {size:,} transitions of {per:,} bytes ({size * per / 2 ** 30:.2f} GiB), fewer than "
                  f"the default {DEFAULT_BUFFER_SIZE:,} ({DEFAULT_BUFFER_SIZE * per / 2 ** 30:.1f} GiB): what fits in "
                  f"{BUFFER_MEMORY_SHARE:.0%} of the {free / 2 ** 30:.1f} GiB available", file=sys.stderr, flush=True)
        return dataclasses.replace(config, buffer_size=size)

    # --- checkpoints ------------------------------------------------------------
    def checkpoint(self, progress=None):
        """The checkpoint's content; `progress` is the loop's state (`progress()`), None before it runs."""
        return {**self._model_checkpoint(), "metrics": self.metrics, "progress": progress}

    def _model_checkpoint(self):
        """The model's part of a checkpoint, with the step it is at: ``best.pt``'s content."""
        return {**self.model.checkpoint(), "format": FORMAT, "env_steps": self.env_steps,
                "episodes": self.episodes, "recent": self.recent, "run_id": self.run_id}

    @classmethod
    def resume(cls, run_dir, steps=None, progress=True, expect=None, device=None, tensorboard=True):
        """Continue the run in `run_dir` from its latest checkpoint (to `steps` env steps in all),
        on `device` if given (else the run's own), its TensorBoard log too (`tensorboard`).

        `expect` (what a command line gave beside ``--resume``: `TrainConfig` fields, ``gamma``, and
        ``scenario`` a `Scenario`) must agree with the run: a contradiction raises
        `InvalidInput` naming each flag, before anything is allocated or written.
        `resume_note` says when the resume cannot be exact (no saved replay buffer)."""
        _check_resumable(run_dir)
        saved = load_training_checkpoint(run_dir)
        config, algo_config, scenario = Trained.configs(saved, Path(run_dir) / CHECKPOINT_NAME)
        _check_folder_algo(run_dir, config.algo)
        has = {**asdict(config), "gamma": algo_config.gamma, "scenario": scenario}
        contradictions = [f"{_option(key)} {_shown(value)} (the run has {_shown(has[key])})"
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
            metrics = read_metrics(run_dir)
        model = Trained.from_checkpoint(saved, Path(run_dir) / CHECKPOINT_NAME, resolve_device(config.device),
                                        configs=(config, algo_config, scenario))
        trainer = cls(scenario, out=run_dir, progress=progress, model=model, tensorboard=tensorboard, resumed={
            "env_steps": saved["env_steps"], "episodes": saved["episodes"], "recent": saved.get("recent"),
            "metrics": [line for line in metrics if line["env_steps"] <= saved["env_steps"]],
            "progress": saved.get("progress"), "run_id": saved.get("run_id")})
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
            if replay.get("run_id") != self._saved_run_id:
                reason = (f"{path} belongs to another run (run id {replay.get('run_id')}, the checkpoint's "
                          f"{self._saved_run_id}: copied from another run folder?)")
            elif replay["env_steps"] != self.env_steps:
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
        write_metrics(self.out, self.metrics)

    def _save_buffer(self):
        buffer, path = self.learner.buffer, self.out / REPLAY_NAME
        if buffer is None:
            return
        if buffer.nbytes > self.config.replay_save_mib * 2 ** 20:
            path.unlink(missing_ok=True)  # a stale buffer must not be taken for this checkpoint's
            return
        write_tensors(path, {"env_steps": self.env_steps, "run_id": self.run_id, "buffer": buffer.state_dict()})

    # --- the loop -----------------------------------------------------------------
    def policy(self, deterministic=True):
        return LearnedPolicy(self.agent, self.inputs, self.normalisers, deterministic, name=self.config.algo)

    def evaluate(self, episodes=None, seed=None):
        c = self.config
        return evaluate(self.scenario, self.policy(), episodes or c.eval_episodes,
                        c.eval_seed if seed is None else seed, progress=False)

    def _observers(self):
        """The trainer's own callbacks: the progress bar, and the TensorBoard log (ten points of the
        learner's statistics per evaluation interval) where the run has a folder."""
        board = ([TensorBoardLog(self.out / TENSORBOARD_FOLDER, max(1, self.config.eval_every // 10))]
                 if self.tensorboard and self.out is not None else [])
        return [ProgressBar(self.progress_bar)] + board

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
        # a checkpoint written while callbacks did this work keeps it under their class names
        former = saved["callbacks"]
        self.best_evaluation = (saved["best_evaluation"] if "best_evaluation" in saved
                                else former.get("EvaluateAndCheckpoint", {}).get("best"))
        if self.eve_histories is not None:
            self.eve_histories.load_state_dict(saved["eve_histories"] if "eve_histories" in saved
                                               else former["FineTunePredictor"])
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
                "best_evaluation": self.best_evaluation,
                "eve_histories": None if self.eve_histories is None else self.eve_histories.state_dict(),
                "callbacks": {type(cb).__name__: cb.state_dict() for cb in self.callbacks}}

    def train(self, callbacks=()):
        """Run to `config.steps` env steps; returns the final evaluation on the test seeds
        (`test_seed` on; docs/MODEL.md, "Evaluation protocol"), as ``eval.json`` holds it.

        Every step: the copies act and their transitions are stored, the learner learns, the
        predictor is fine-tuned when due (`fine_tune_predictor`), the callbacks see the step
        (`Callback.on_step`), then every `eval_every` env steps and at the last the policy is
        evaluated on the validation seeds and the run checkpointed (`evaluate_and_checkpoint`).
        `callbacks` (`marjam.learning.callbacks.Callback`s) observe after the trainer's own
        (`_observers`); one whose ``on_step`` or ``on_evaluation`` returns False ends the run after
        this step (as an SB3 callback's), with its closing evaluation and checkpoint.  The run ends
        with the policy `TrainConfig.final_policy` names (`_final_policy`).

        The run folder is locked while it runs (`marjam.runs.lock.folder_lock`): a second writer
        into it is refused."""
        with folder_lock(self.out, "the run folder"):
            return self._train(callbacks)

    def _train(self, callbacks):
        c = self.config
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            write_config(self.out, c, asdict(self.algo_config), self.scenario)
        self.callbacks = self._observers() + list(callbacks)
        """What observes this run: the trainer's own callbacks, then `train`'s."""
        self.raw = self._start()
        self._next_evaluation = _next_multiple(self.env_steps, c.eval_every)
        self._next_fine_tuning = _next_multiple(self.env_steps, c.predictor_finetune_every)
        self._tell("on_start", RunStart(
            algo=c.algo, scenario=self.scenario.name, steps=c.steps, env_steps=self.env_steps, eval_s=self.eval_s,
            metrics=copy.deepcopy(tuple(self.metrics)), starting=self.sim.slot == 0))
        carry_on = True
        while self.env_steps < c.steps and carry_on and not self._out_of_time():
            self.raw = self._step(self.raw)
            self.env_steps += c.envs
            self.stats = self.learner.learn(self.env_steps) or self.stats
            if self.eve_histories is not None:
                self.eve_histories.add(self.sim)
                if self.env_steps >= self._next_fine_tuning:
                    self.fine_tune_predictor()
                    self._next_fine_tuning += c.predictor_finetune_every
            carry_on = self._tell("on_step", self._step_info())
            if self.env_steps >= self._next_evaluation or self.env_steps >= c.steps:
                carry_on = self.evaluate_and_checkpoint() and carry_on
                self._next_evaluation += c.eval_every
        if not self.metrics or self.metrics[-1]["env_steps"] != self.env_steps:  # ended early
            self.evaluate_and_checkpoint()
        self.ends_with = self._final_policy()
        result = self.evaluate(seed=c.test_seed)
        final = (write_eval(self.out, result, self.ends_with) if self.out is not None
                 else final_evaluation(result, self.ends_with))
        self._tell("on_end", copy.deepcopy(final))
        return final

    def _tell(self, hook, what):
        """Hand `what` to every callback's `hook`, in order; False where one asked to end the run."""
        answers = [getattr(callback, hook)(what) for callback in self.callbacks]
        return all(answer is not False for answer in answers)

    def _step_info(self):
        """What the callbacks see of the step just taken (`StepInfo`): copies, never the trainer's arrays."""
        sim = self.sim
        return StepInfo(env_steps=self.env_steps, episodes=self.episodes, reward=sim.reward.copy(),
                        secrecy=sim.secrecy.copy(), energy_j=sim.energy_j.sum(axis=1), ended=sim.slot == 0,
                        recent_rewards=tuple(self.recent["reward"]), recent_secrecy=tuple(self.recent["secrecy"]),
                        stats=dict(self.stats), eval_s=self.eval_s)

    def fine_tune_predictor(self):
        """Fine-tune the LSTM predictor on the latest Eve histories met in training, with the true
        positions (docs/MODEL.md, "Eves: motion, observation and prediction"): its loss becomes the
        learner's statistic ``predictor_loss``."""
        from .predictor import (
            fine_tune,  # the LSTM's fitting, only for runs that have one
        )

        self.stats["predictor_loss"] = fine_tune(self.predictor, *self.eve_histories.arrays())

    def evaluate_and_checkpoint(self):
        """Evaluate on the validation seeds, keep the model if it is the best so far (where the run
        ends with its best: `keep_best`), add the metrics line, hand it to the callbacks, then
        checkpoint (`save`).  Returns False where a callback asked to end the run."""
        begun = time.perf_counter()
        result = self.evaluate()
        self.eval_s += time.perf_counter() - begun
        self.wall_s = self.clock()
        reward = result["metrics"]["total_reward"]["mean"]
        if self.best_evaluation is None or reward > self.best_evaluation["total_reward"]:
            self.best_evaluation = {"env_steps": self.env_steps, "total_reward": reward}
            if self.config.final_policy == "best":
                self.keep_best()
        line = metrics_line(self.env_steps, self.agent.updates, self.episodes, self.wall_s, self.eval_s,
                            {"episode_reward": _mean(self.recent["reward"]),
                             "episode_secrecy_rate": _mean(self.recent["secrecy"]), **self.stats,
                             **self.learner.diagnostics()},
                            result["metrics"])
        self.metrics.append(line)
        carry_on = self._tell("on_evaluation", copy.deepcopy(line))  # before the checkpoint: theirs is in it
        self.save(self.progress())
        return carry_on

    def _final_policy(self):
        """Put in place the policy the run ends with (`TrainConfig.final_policy`: its best
        evaluation's, or the last); returns the env step it was met at."""
        best = self.best_evaluation
        if self.config.final_policy != "best" or best is None:
            return self.env_steps
        if best["env_steps"] != self.env_steps:
            self.restore_best()
        return best["env_steps"]

    def _step(self, raw):
        """One slot of every copy: act on `raw`, store the transitions, count finished episodes;
        returns the next inputs."""
        for k, v in raw.items():
            self.normalisers[k].update(v)
        sim = self.sim
        demonstration = None
        if self.demonstrator is not None and self.learner.warming_up(self.env_steps):
            demonstration = self.demonstrator.act(sim.obs_alice, sim.obs_bobs, sim.state).reshape(self.config.envs, -1)
        action = self.learner.explore(raw, self.env_steps, demonstration)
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

    def _out_of_time(self):
        """Whether the run's wall-clock has reached `TrainConfig.time_limit_min`."""
        return self.config.time_limit_min is not None and self.clock() >= 60.0 * self.config.time_limit_min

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

def _check_resumable(run_dir):
    """Refuse (`InvalidInput`) a folder that holds a run `resume` cannot continue: a TorchRL learner's."""
    run_dir = Path(run_dir)
    if not (run_dir / CHECKPOINT_NAME).is_file() and (run_dir / TORCHRL_POLICY_NAME).is_file():
        raise InvalidInput(f"{run_dir}: a TorchRL learner's run ({TORCHRL_POLICY_NAME}, no {CHECKPOINT_NAME}): "
                           f"--resume continues the runs of marjam's own learners ({', '.join(ALGORITHMS)}) only; "
                           "train it again into another folder")


def _check_folder_algo(run_dir, algo):
    """Refuse (`InvalidInput`) a checkpoint of another algorithm than the run its folder records
    (``config.json``): a checkpoint copied from another run."""
    path = Path(run_dir) / CONFIG_NAME
    if not path.is_file():
        return
    try:
        recorded = read_json(path, "run config")["train"]["algo"]
    except (BadFile, KeyError, TypeError):
        return  # the checkpoint is the authority; config.json is rewritten when the run continues
    if recorded != algo:
        raise InvalidInput(f"{Path(run_dir) / CHECKPOINT_NAME}: a checkpoint of {algo}, but {path} records a run "
                           f"of {recorded}: the checkpoint is another run's (copied in?); --resume refuses it. "
                           "Put the run's own checkpoint back, or train a new run into another --out")


def _option(key):
    """How the command line spells what `Trainer.resume`'s `expect` names."""
    return {"gamma": "--gamma", "scenario": "SCENARIO"}.get(key) or flag(key)


def _shown(value):
    return f"{value.name!r} (as changed)" if isinstance(value, Scenario) else shown(value)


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


def _next_multiple(steps, every):
    return (steps // every + 1) * every


class EveHistories:
    """The latest Eve histories met in training (each Eve's history rows per copy, at most
    `capacity`), with the Eves' true positions: what `Trainer.fine_tune_predictor` fits the LSTM
    predictor on (the paper's periodic fine-tuning)."""

    def __init__(self, capacity=20_000):
        self.capacity = capacity
        self.hist, self.target, self.size = deque(), deque(), 0

    def add(self, sim):
        """The histories and positions of this step of every copy of `sim`, the oldest dropped past `capacity`."""
        self.hist.append(sim.eve_hist.reshape(-1, *sim.eve_hist.shape[2:]).astype(np.float32))
        self.target.append(sim.eve_pos.reshape(-1, 3).astype(np.float32))
        self.size += len(self.hist[-1])
        while self.size > self.capacity:
            self.size -= len(self.hist.popleft())
            self.target.popleft()

    def arrays(self):
        """(histories, true positions), one row per Eve and step kept."""
        return np.concatenate(self.hist), np.concatenate(self.target)

    def state_dict(self):
        return {"hist": list(self.hist), "target": list(self.target), "size": self.size}

    def load_state_dict(self, state):
        self.hist = deque(np.asarray(h) for h in state["hist"])
        self.target = deque(np.asarray(t) for t in state["target"])
        self.size = int(state["size"])


def train(scenario, out=None, progress=True, algo_config=None, **config):
    """Train with `TrainConfig(**config)`; returns (trainer, final evaluation)."""
    trainer = Trainer(scenario, TrainConfig(**config), algo_config=algo_config, out=out, progress=progress)
    return trainer, trainer.train()


__all__ = ["ACTOR_LAYOUTS", "ALGORITHMS", "LearnedPolicy", "TrainConfig", "Trainer", "train"]


def evaluate_beside_baselines(scenario, trained_result, baselines=("random", "hover")):
    """[trained, then each of `baselines`] evaluations under the same protocol (episodes and seeds)."""
    out = [trained_result]
    for name in baselines:
        policy, run_on = make_policy(name, scenario, seed=trained_result["seed"])
        out.append(evaluate(run_on, policy, trained_result["episodes"], trained_result["seed"], progress=False))
    return out
