"""The training loop's periodic side jobs, as small objects the loop calls (as SB3's callbacks).

`Trainer.train` steps the copies, hands the transitions to its learner, lets it learn, then
calls every callback's `on_step` in order; `on_start` before the first step and `on_end` after
the last, and `on_checkpoint` just before each checkpoint is taken.  A callback with state a
resumed run must continue from gives it in `state_dict` (kept in the checkpoint's progress) and
takes it back in `load_state_dict`.
"""

import time
import warnings
from collections import deque
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..errors import Notice
from ..evaluation import METRICS


class Callback:
    """Does nothing; subclasses override what they need."""

    def on_start(self, trainer):
        pass

    def on_step(self, trainer):
        pass

    def on_end(self, trainer):
        pass

    def on_checkpoint(self, trainer):
        """Just before the checkpoint of this step is taken: bring what it writes up to this step."""

    def state_dict(self):
        return {}

    def load_state_dict(self, state):
        pass


def _next_multiple(steps, every):
    return (steps // every + 1) * every


class FineTunePredictor(Callback):
    """Keeps the latest Eve histories met in training with the true positions, and fine-tunes the
    LSTM predictor on them every `every` env steps (the paper's periodic fine-tuning)."""

    def __init__(self, every, capacity=20_000):
        self.every, self.capacity = every, capacity
        self.hist, self.target, self.size = deque(), deque(), 0

    def on_start(self, trainer):
        self.next = _next_multiple(trainer.env_steps, self.every)

    def on_step(self, trainer):
        sim = trainer.sim
        self.hist.append(sim.eve_hist.reshape(-1, *sim.eve_hist.shape[2:]).astype(np.float32))
        self.target.append(sim.eve_pos.reshape(-1, 3).astype(np.float32))
        self.size += len(self.hist[-1])
        while self.size > self.capacity:
            self.size -= len(self.hist.popleft())
            self.target.popleft()
        if trainer.env_steps >= self.next:
            from .predictor import (
                fine_tune,  # the LSTM's fitting, only for runs that have one
            )

            trainer.stats["predictor_loss"] = fine_tune(trainer.predictor, np.concatenate(self.hist),
                                                        np.concatenate(self.target))
            self.next += self.every

    def state_dict(self):
        return {"hist": list(self.hist), "target": list(self.target), "size": self.size}

    def load_state_dict(self, state):
        self.hist = deque(np.asarray(h) for h in state["hist"])
        self.target = deque(np.asarray(t) for t in state["target"])
        self.size = int(state["size"])


class EvaluateAndCheckpoint(Callback):
    """Every `every` env steps, and at the last: evaluate on the validation seeds, add the line
    to the run's metrics and checkpoint the run (`Trainer.save`).  An evaluation above every
    earlier one keeps the model as the run's best (`Trainer.keep_best`); with
    ``final_policy='best'`` the run ends with that model (`Trainer.restore_best`)."""

    def __init__(self, every):
        self.every = every
        self.last = None
        """The latest evaluation (the progress bar shows it)."""
        self.best = None
        """{'env_steps', 'total_reward'} of the best evaluation so far (None before the first)."""

    def on_start(self, trainer):
        self.next = _next_multiple(trainer.env_steps, self.every)

    def on_step(self, trainer):
        if trainer.env_steps >= self.next or trainer.env_steps >= trainer.config.steps:
            self._evaluate(trainer)
            self.next += self.every

    def _evaluate(self, trainer):
        begun = time.perf_counter()
        self.last = trainer.evaluate()
        trainer.eval_s += time.perf_counter() - begun
        trainer.wall_s = trainer.clock()
        reward = self.last["metrics"]["total_reward"]["mean"]
        if self.best is None or reward > self.best["total_reward"]:
            self.best = {"env_steps": trainer.env_steps, "total_reward": reward}
            if trainer.config.final_policy == "best":
                trainer.keep_best()
        trainer.metrics.append(trainer.metrics_line(self.last))
        for callback in trainer.callbacks:
            callback.on_checkpoint(trainer)
        trainer.save(trainer.progress())

    def on_end(self, trainer):
        if not trainer.metrics or trainer.metrics[-1]["env_steps"] != trainer.env_steps:  # stopped early
            self._evaluate(trainer)
        if trainer.config.final_policy == "best" and self.best is not None:
            trainer.ends_with = self.best["env_steps"]
            if self.best["env_steps"] != trainer.env_steps:
                trainer.restore_best()

    def state_dict(self):
        return {"best": self.best}

    def load_state_dict(self, state):
        self.best = state.get("best")


class ProgressBar(Callback):
    """A tqdm bar of env steps, with the recent training reward and secrecy and the last evaluation."""

    def __init__(self, evaluations, enabled=True):
        self.evaluations, self.enabled = evaluations, enabled

    def on_start(self, trainer):
        c = trainer.config
        self.bar = tqdm(total=c.steps, initial=trainer.env_steps, unit="step", desc=f"{c.algo} on {trainer.scenario.name}",
                        disable=not self.enabled, dynamic_ncols=True)
        self.shown = trainer.env_steps

    def on_step(self, trainer):
        self.bar.update(trainer.env_steps - self.shown)
        self.shown = trainer.env_steps
        post, recent = {}, trainer.recent
        if recent["reward"]:
            post["reward"] = f"{np.mean(recent['reward']):.1f}"
            post["secrecy"] = f"{np.mean(recent['secrecy']):.1f} bit/s/Hz"
        if self.evaluations.last is not None:
            post["eval_reward"] = f"{self.evaluations.last['metrics']['total_reward']['mean']:.1f}"
        self.bar.set_postfix(post, refresh=False)

    def on_end(self, trainer):
        self.bar.close()


TENSORBOARD_FOLDER = "tensorboard"
"""In a run folder: the run's TensorBoard log (`TensorBoardLog`)."""


class TensorBoardMissing(Notice):
    """The optional `tensorboard` package is not installed, so a run writes no TensorBoard log."""


_STAT_UNITS = {"entropy": "nats", "cvae_kl": "nats", "approx_kl": "nats"}
"""The units of the learners' statistics that have one (the losses have none)."""

_EPISODE_TOTALS = ("total_reward", "total_secrecy_rate", "total_energy_j")
"""The evaluation's metrics (`marjam.evaluation.METRICS`) a training episode's totals are logged as."""


def _named(name, unit):
    """`name` with its unit appended, unless it has none or the name says it already:
    ``total_secrecy_rate`` in bit/s/Hz is ``total_secrecy_rate_bit_s_Hz``, ``total_energy_j`` stays."""
    suffix = unit.replace("/", "_")
    return name if not suffix or name.lower().endswith(f"_{suffix.lower()}") else f"{name}_{suffix}"


class TensorBoardLog(Callback):
    """The run's curves as a TensorBoard log in `folder`, against env steps (summed over the copies):

    - ``train_episode/<metric>``: the training episodes' totals, named and in the units of the
      evaluation's metrics: ``total_reward``, ``total_secrecy_rate_bit_s_Hz``, ``total_energy_j``;
      at the env step the episodes end, the mean over the copies whose episode ended there.
    - ``train/<statistic>``: the learner's statistics of its latest update (its losses, SAC's
      temperature ``alpha``, the CVAE's ``reconstruction`` and ``cvae_kl_nats``, SAC-CVAE's
      batch-mean advantage condition ``zeta`` and behaviour-cloning ``regulariser``, PPO's
      ``approx_kl_nats``, ..., and ``predictor_loss`` where the LSTM was fine-tuned), every `every`
      env steps and at every evaluation, where they are the ``train`` entries of its metrics.jsonl line.
    - ``eval/<metric>/<mean|std|min|max>``: every evaluation's metrics, its metrics.jsonl line's ``eval``.
    - ``time/env_steps_per_s``: env steps per second of training since the previous point, the
      evaluations' time left out.

    A name that has a unit and does not say it gets it appended (`_named`).  metrics.jsonl stays the
    run's record; this log is a view of the same numbers (as float32) and a few more.

    A resumed run continues the log.  Every point up to a checkpoint is written and flushed before
    the checkpoint is taken (`on_checkpoint`); the resumed run's writer opens with ``purge_step``
    one past the checkpoint's step, so TensorBoard drops the points the stopped run wrote after the
    checkpoint, and the resumed run writes them again: no step twice.  A resume from a checkpoint
    without this log's state (a run trained without the log) starts the log again (``purge_step``
    0) with its evaluations filled in from metrics.jsonl.

    Without the `tensorboard` package (the extra ``marjam[tensorboard]``) nothing is written, and a
    `TensorBoardMissing` warning says so.
    """

    def __init__(self, folder, every):
        self.folder, self.every = Path(folder), every
        self.writer = None
        self._restored = None

    def on_start(self, trainer):
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            warnings.warn("the tensorboard package is not installed, so training writes no TensorBoard log "
                          "(metrics.jsonl has the evaluations): pip install 'marjam[tensorboard]'",
                          TensorBoardMissing, stacklevel=2)
            return
        step, restored, self._restored = trainer.env_steps, self._restored, None
        if restored is not None:  # the log is written up to this checkpoint's step
            self.totals = {k: np.asarray(v, dtype=np.float64).copy() for k, v in restored.items()}
            purge_step, self.lines_logged = step + 1, len(trainer.metrics)
        else:  # a fresh run, or a resumed one that kept no log: start it again
            unknown = np.where(trainer.sim.slot == 0, 0.0, np.nan)  # an episode whose start was not seen
            self.totals = {name: unknown.copy() for name in _EPISODE_TOTALS}
            purge_step, self.lines_logged = 0, 0
        self.writer = SummaryWriter(self.folder, purge_step=purge_step)
        self.seen = step  # the env step whose points are written
        self.stats_step = step if restored is not None else -1  # the same, for the learner's statistics
        self.next_point = _next_multiple(step, self.every)
        self.clock = (step, time.perf_counter(), trainer.eval_s)
        if restored is None:  # the evaluations so far filled in, with the statistics their lines hold
            for line in trainer.metrics:
                self._log_statistics(line["env_steps"], {k: v for k, v in line["train"].items() if k not in
                                                         ("episode_reward", "episode_secrecy_rate") and v is not None})
        self._log_evaluations(trainer)

    def on_step(self, trainer):
        if self.writer is not None:
            self._catch_up(trainer)

    def on_checkpoint(self, trainer):
        if self.writer is not None:
            self._catch_up(trainer, point=True)
            self.writer.flush()

    def on_end(self, trainer):
        if self.writer is not None:
            self._catch_up(trainer)
            self.writer.close()
            self.writer = None

    def state_dict(self):
        return {} if self.writer is None else {"totals": {k: v.copy() for k, v in self.totals.items()}}

    def load_state_dict(self, state):
        self._restored = state.get("totals")

    def _catch_up(self, trainer, point=False):
        """Write this step's points, each once: the episodes that ended, the learner's statistics
        when due (or at a checkpoint: `point`), and the evaluations not yet logged."""
        step, sim = trainer.env_steps, trainer.sim
        if step > self.seen:
            self.seen = step
            self.totals["total_reward"] += sim.reward
            self.totals["total_secrecy_rate"] += sim.secrecy
            self.totals["total_energy_j"] += sim.energy_j.sum(axis=1)
            ended = sim.slot == 0  # the copies whose episode ended at this step (and began again)
            if ended.any():
                for name, total in self.totals.items():
                    known = total[ended][np.isfinite(total[ended])]
                    if known.size:
                        self.writer.add_scalar(f"train_episode/{_named(name, METRICS[name][1])}", known.mean(), step)
                    total[ended] = 0.0
        if point or step >= self.next_point:
            self._log_statistics(step, trainer.stats, trainer.eval_s)
        self._log_evaluations(trainer)

    def _log_statistics(self, step, stats, eval_s=None):
        """The learner's statistics at `step` and, with `eval_s` (the run's evaluation seconds so
        far), the training speed since the previous point."""
        if step <= self.stats_step:
            return
        self.stats_step, self.next_point = step, _next_multiple(step, self.every)
        for key, value in stats.items():
            self.writer.add_scalar(f"train/{_named(key, _STAT_UNITS.get(key, ''))}", value, step)
        if eval_s is not None:
            steps_then, then, eval_s_then = self.clock
            now = time.perf_counter()
            seconds = (now - then) - (eval_s - eval_s_then)
            if step > steps_then and seconds > 0:
                self.writer.add_scalar("time/env_steps_per_s", (step - steps_then) / seconds, step)
            self.clock = (step, now, eval_s)

    def _log_evaluations(self, trainer):
        """The evaluations of the metrics.jsonl lines not yet logged."""
        for line in trainer.metrics[self.lines_logged:]:
            step = line["env_steps"]
            for name, summary in line["eval"].items():
                tag = _named(name, METRICS.get(name, ("", ""))[1])
                for statistic, value in summary.items():
                    self.writer.add_scalar(f"eval/{tag}/{statistic}", value, step)
        self.lines_logged = len(trainer.metrics)
