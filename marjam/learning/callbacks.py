"""The training loop's periodic side jobs, as small objects the loop calls (as SB3's callbacks).

`Trainer.train` steps the copies, hands the transitions to its learner, lets it learn, then
calls every callback's `on_step` in order; `on_start` before the first step and `on_end` after
the last.  A callback with state a resumed run must continue from gives it in `state_dict` (kept
in the checkpoint's progress) and takes it back in `load_state_dict`.
"""

import time
from collections import deque

import numpy as np
from tqdm import tqdm


class Callback:
    """Does nothing; subclasses override what they need."""

    def on_start(self, trainer):
        pass

    def on_step(self, trainer):
        pass

    def on_end(self, trainer):
        pass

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
