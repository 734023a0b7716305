"""What watches a training run from outside, as small objects the trainer hands what happened:
BenchMARL's callbacks, with SB3's way to stop early.

`marjam.learning.Trainer.train` does the run's work itself (stepping, learning, the predictor's
fine-tuning, evaluations and checkpoints, the best model, the final policy), and hands each
callback, in order: a `RunStart` before the first step (`on_start`), a `StepInfo` after every
step (`on_step`), each periodic evaluation's ``metrics.jsonl`` line before its checkpoint is
taken (`on_evaluation`), and the final evaluation, as ``eval.json`` holds it (`on_end`).  What a
callback is handed is its own copy: it observes and cannot change the run, except to end it early,
by returning False from `on_step` or `on_evaluation`.  A callback with state a resumed run must
continue from gives it in `state_dict` (kept in the checkpoint's progress under its class name)
and takes it back in `load_state_dict`, before `on_start`.
"""

import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..errors import Notice
from ..evaluation import METRICS
from ..runs.folder import EPISODE_MEANS


@dataclass(frozen=True)
class RunStart:
    """The run as it starts or resumes."""

    algo: str
    scenario: str
    """The scenario's name."""
    steps: int
    """The run's budget, in env steps summed over the copies."""
    env_steps: int
    """The env steps taken already (0, or a resumed run's)."""
    eval_s: float
    """The seconds spent evaluating so far."""
    metrics: tuple
    """The ``metrics.jsonl`` lines so far (a resumed run's)."""
    starting: np.ndarray
    """bool [copies]: the copies whose episode starts now (a resumed run's others are in progress)."""


@dataclass(frozen=True)
class StepInfo:
    """One step of every copy, after the learner's update (and the predictor's fine-tuning, when due)."""

    env_steps: int
    episodes: int
    """The training episodes finished so far."""
    reward: np.ndarray
    """[copies] the team reward of this step."""
    secrecy: np.ndarray
    """[copies] the secrecy rate of this step (bit/s/Hz)."""
    energy_j: np.ndarray
    """[copies] the propulsion energy of this step, summed over the UAVs (J)."""
    ended: np.ndarray
    """bool [copies]: the copies whose episode ended at this step (and began again)."""
    recent_rewards: tuple
    """The total rewards of the latest training episodes (up to 20)."""
    recent_secrecy: tuple
    """Their total secrecy rates (bit/s/Hz)."""
    stats: dict
    """The learner's statistics of its latest update (and ``predictor_loss``)."""
    eval_s: float
    """The seconds spent evaluating so far."""


class Callback:
    """Does nothing; subclasses override what they need.  `on_step` and `on_evaluation` may return
    False to end the run after this step (anything else, None included, lets it go on)."""

    def on_start(self, run):
        """Before the first step: `run`, a `RunStart`."""

    def on_step(self, step):
        """After each step: `step`, a `StepInfo`."""

    def on_evaluation(self, line):
        """After each evaluation, before its checkpoint: `line`, its ``metrics.jsonl`` line.  What
        this callback's `state_dict` holds is brought up to this step here."""

    def on_end(self, final):
        """After the final evaluation: `final`, the ``eval.json`` record (`marjam.runs.folder.write_eval`)."""

    def state_dict(self):
        return {}

    def load_state_dict(self, state):
        pass


def _next_multiple(steps, every):
    return (steps // every + 1) * every


def final_env_steps(run):
    """The env steps a `RunStart`'s run ends at: its copies step together, so the budget rounded up
    to a whole number of steps of them (10,016 for 10,000 over 32 copies)."""
    copies, left = len(run.starting), max(0, run.steps - run.env_steps)
    return run.env_steps + -(-left // copies) * copies


class ProgressBar(Callback):
    """A tqdm bar of env steps, with the recent training reward and secrecy and the last evaluation."""

    def __init__(self, enabled=True):
        self.enabled = enabled
        self.post = {}

    def on_start(self, run):
        self.bar = tqdm(total=final_env_steps(run), initial=run.env_steps, unit="step",
                        desc=f"{run.algo} on {run.scenario}", disable=not self.enabled, dynamic_ncols=True)
        self.shown = run.env_steps

    def on_step(self, step):
        self.bar.update(step.env_steps - self.shown)
        self.shown = step.env_steps
        if step.recent_rewards:
            self.post["reward"] = f"{np.mean(step.recent_rewards):.1f}"
            self.post["secrecy"] = f"{np.mean(step.recent_secrecy):.1f} bit/s/Hz"
        self.bar.set_postfix(self.post, refresh=False)

    def on_evaluation(self, line):
        self.post["eval_reward"] = f"{line['eval']['total_reward']['mean']:.1f}"
        self.bar.set_postfix(self.post, refresh=False)

    def on_end(self, final):
        self.bar.close()


class TensorBoardMissing(Notice):
    """The optional `tensorboard` package is not installed, so a run writes no TensorBoard log."""


_STAT_UNITS = {"entropy": "nats", "target_entropy": "nats", "cvae_kl": "nats", "approx_kl": "nats"}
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
    the checkpoint is taken (`on_evaluation`); the resumed run's writer opens with ``purge_step``
    one past the checkpoint's step, so TensorBoard drops the points the stopped run wrote after the
    checkpoint, and the resumed run writes them again: no step twice.  A resume from a checkpoint
    without this log's state (a run trained without the log) starts the log again (``purge_step``
    0) with its evaluations filled in from metrics.jsonl.

    Without the `tensorboard` package (a dependency of marjam, but removable) nothing is written, and a
    `TensorBoardMissing` warning says so.
    """

    def __init__(self, folder, every):
        self.folder, self.every = Path(folder), every
        self.writer = None
        self._restored = None

    def on_start(self, run):
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            warnings.warn("the tensorboard package is not installed, so training writes no TensorBoard log "
                          "(metrics.jsonl has the evaluations): pip install tensorboard",
                          TensorBoardMissing, stacklevel=2)
            return
        step, restored, self._restored = run.env_steps, self._restored, None
        if restored is not None:  # the log is written up to this checkpoint's step
            self.totals = {k: np.asarray(v, dtype=np.float64).copy() for k, v in restored.items()}
            purge_step = step + 1
        else:  # a fresh run, or a resumed one that kept no log: start it again
            unknown = np.where(run.starting, 0.0, np.nan)  # an episode whose start was not seen
            self.totals = {name: unknown.copy() for name in _EPISODE_TOTALS}
            purge_step = 0
        self.writer = SummaryWriter(self.folder, purge_step=purge_step)
        self.seen = step  # the env step whose points are written
        self.stats_step = step if restored is not None else -1  # the same, for the learner's statistics
        self.stats_logged = set()  # the statistics written at stats_step
        self.next_point = _next_multiple(step, self.every)
        self.clock = (step, time.perf_counter(), run.eval_s)
        if restored is None:  # the evaluations so far filled in, with the statistics their lines hold
            for line in run.metrics:
                self._log_statistics(line["env_steps"], _statistics(line))
            for line in run.metrics:
                self._log_evaluation(line)

    def on_step(self, step):
        """Write this step's points, each once: the episodes that ended, and the learner's
        statistics when due."""
        if self.writer is None:
            return
        if step.env_steps > self.seen:
            self.seen = step.env_steps
            self.totals["total_reward"] += step.reward
            self.totals["total_secrecy_rate"] += step.secrecy
            self.totals["total_energy_j"] += step.energy_j
            if step.ended.any():
                for name, total in self.totals.items():
                    known = total[step.ended][np.isfinite(total[step.ended])]
                    if known.size:
                        self.writer.add_scalar(f"train_episode/{_named(name, METRICS[name][1])}", known.mean(),
                                               step.env_steps)
                    total[step.ended] = 0.0
        if step.env_steps >= self.next_point:
            self._log_statistics(step.env_steps, step.stats, step.eval_s)

    def on_evaluation(self, line):
        """The evaluation, and the learner's statistics at its step, written and flushed before the checkpoint."""
        if self.writer is None:
            return
        self._log_statistics(line["env_steps"], _statistics(line), line["eval_s"])
        self._log_evaluation(line)
        self.writer.flush()

    def on_end(self, final):
        if self.writer is not None:
            self.writer.close()
            self.writer = None

    def state_dict(self):
        return {} if self.writer is None else {"totals": {k: v.copy() for k, v in self.totals.items()}}

    def load_state_dict(self, state):
        self._restored = state.get("totals")

    def _log_statistics(self, step, stats, eval_s=None):
        """The learner's statistics at `step` (each once: an evaluation's diagnostics join the
        step's statistics) and, with `eval_s` (the run's evaluation seconds so far), at a new step
        the training speed since the previous point."""
        new_step = step > self.stats_step
        if not new_step and (step < self.stats_step or not stats.keys() - self.stats_logged):
            return
        if new_step:
            self.stats_step, self.next_point, self.stats_logged = step, _next_multiple(step, self.every), set()
        for key, value in stats.items():
            if key not in self.stats_logged:
                self.writer.add_scalar(f"train/{_named(key, _STAT_UNITS.get(key, ''))}", value, step)
        self.stats_logged |= stats.keys()
        if eval_s is not None and new_step:
            steps_then, then, eval_s_then = self.clock
            now = time.perf_counter()
            seconds = (now - then) - (eval_s - eval_s_then)
            if step > steps_then and seconds > 0:
                self.writer.add_scalar("time/env_steps_per_s", (step - steps_then) / seconds, step)
            self.clock = (step, now, eval_s)

    def _log_evaluation(self, line):
        """The evaluation of a metrics.jsonl line."""
        step = line["env_steps"]
        for name, summary in line["eval"].items():
            tag = _named(name, METRICS.get(name, ("", ""))[1])
            for statistic, value in summary.items():
                self.writer.add_scalar(f"eval/{tag}/{statistic}", value, step)


def _statistics(line):
    """The learner's statistics a metrics.jsonl line holds: its ``train`` but the episodes' means."""
    return {k: v for k, v in line["train"].items() if k not in EPISODE_MEANS and v is not None}
