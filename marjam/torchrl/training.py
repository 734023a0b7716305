"""What the TorchRL learners share, written once: the run's settings, periodic evaluations under
marjam's protocol into ``metrics.jsonl``, the best policy kept, the run folder.

A run folder of a TorchRL learner holds what `marjam.learning.Trainer`'s does, written by the
same code (`marjam.runs.folder`): ``config.json``, ``metrics.jsonl`` (one line per evaluation:
``env_steps``, ``updates``, ``episodes``, ``wall_s``, ``eval_s``, ``train`` and ``eval``, the
metrics of docs/MODEL.md, "Evaluation protocol", on the validation seeds), ``eval.json`` (the
final evaluation on the test seeds, with ``policy_env_steps``), and instead of ``checkpoint.pt``
the actors' weights, ``torchrl_policy.pt`` (`load_torchrl_policy`).  A run cannot be resumed.
A line's ``train`` holds ``episode_secrecy_rate`` None: the collectors keep the episodes' reward only.
"""

import copy
import dataclasses
import logging
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..errors import InvalidInput
from ..evaluation import evaluate
from ..files import write_tensors
from ..learning.device import resolve_device
from ..runs.folder import (
    TORCHRL_POLICY_NAME,
    final_evaluation,
    metrics_line,
    write_config,
    write_eval,
    write_metrics,
)
from ..runs.settings import TrainConfig, pace
from .policy import TorchRLPolicy


def check_train_config(train, algo):
    """`train` (a `TrainConfig`) as a TorchRL learner runs it: the settings only marjam's own
    trainer has (the LSTM predictor, a joint actor, the fair-share input) are refused."""
    train = train or TrainConfig(algo=algo)
    refused = [(flag, value) for flag, value, default in (
        ("predictor", train.predictor, False), ("actor", train.actor, "per-agent"),
        ("budget_share", train.budget_share, False)) if value not in (None, default)]
    if refused:
        said = "; ".join(f"{flag} {value!r}" for flag, value in refused)
        raise InvalidInput(f"{algo} reads each agent's raw observation and the global state: it has no LSTM "
                           f"predictor, joint actor or fair-share input, and {said} asks for one")
    return train


def episode_returns(rewards, done, running):
    """Close the episodes of a collected batch: `rewards` and `done` [B, T] (the team reward and the
    episode ends), `running` [B] the partial sums carried from the last batch (updated in place).
    Returns the totals of the episodes that ended, in order."""
    finished = []
    for t in range(rewards.shape[1]):
        running += rewards[:, t]
        for i in np.flatnonzero(done[:, t]):
            finished.append(float(running[i]))
        running[done[:, t]] = 0.0
    return finished


class RunLog:
    """A TorchRL learner's run: evaluations every `eval_every` env steps (`TrainConfig`; the
    evaluation protocol on the validation seeds), each a ``metrics.jsonl`` line, the policy of the best kept
    (``final_policy: best``), and at the end the final evaluation on the test seeds.

    `actor` is the trained module (`TorchRLPolicy` plays it); `out` the run folder, or None.
    """

    def __init__(self, algo, scenario, train, algo_config, actor, out=None, progress=True):
        self.started = time.perf_counter()
        self.algo, self.scenario, self.train, self.algo_config = algo, scenario, train, algo_config
        self.actor, self.out = actor, Path(out) if out is not None else None
        self.metrics, self.recent = [], []
        self.episodes, self.updates, self.eval_s = 0, 0, 0.0
        self.next_eval = train.eval_every
        self.best = None  # (total reward, env steps, the actor's weights)
        self.ends_with = None
        self.config_record = None
        """The ``config.json`` record, where the run has a folder (the policy file holds it too)."""
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            self.config_record = write_config(self.out, train, {"name": algo, **asdict(algo_config)}, scenario)
        if "RL_LOGGING_LEVEL" not in os.environ:  # TorchRL's INFO lines (a storage's first fill) go to
            logging.getLogger("torchrl").setLevel(logging.WARNING)  # stdout, between the progress bars
        self.bar = tqdm(total=train.steps, unit="step", desc=f"{algo} on {scenario.name}", file=sys.stderr,
                        disable=not progress, dynamic_ncols=True)

    def policy(self):
        return TorchRLPolicy(self.actor, name=self.algo)

    def evaluate(self, seed, episodes=None):
        return evaluate(self.scenario, self.policy(), episodes or self.train.eval_episodes, seed, progress=False)

    def after_batch(self, env_steps, finished_returns, stats):
        """Count a batch of training (`env_steps` in all so far); evaluate when one is due."""
        self.episodes += len(finished_returns)
        self.recent = (self.recent + list(finished_returns))[-20:]
        self.bar.update(env_steps - self.bar.n)
        if env_steps < self.next_eval and env_steps < self.train.steps:
            return
        while self.next_eval <= env_steps:
            self.next_eval += self.train.eval_every
        began = time.perf_counter()
        result = self.evaluate(self.train.eval_seed)
        self.eval_s += time.perf_counter() - began
        reward = result["metrics"]["total_reward"]["mean"]
        if self.best is None or reward > self.best[0]:
            self.best = (reward, env_steps, copy.deepcopy(self.actor.state_dict()))
        self.metrics.append(metrics_line(
            env_steps, self.updates, self.episodes, time.perf_counter() - self.started, self.eval_s,
            {"episode_reward": float(np.mean(self.recent)) if self.recent else None, **stats}, result["metrics"]))
        self.bar.set_postfix(eval_reward=f"{reward:.1f}", refresh=False)
        if self.out is not None:
            write_metrics(self.out, self.metrics)

    def finish(self, env_steps):
        """End the run: the best policy put back (``final_policy: best``), its weights saved, the
        final evaluation on the test seeds (``eval.json``); returns that evaluation."""
        self.bar.close()
        self.ends_with = env_steps
        if self.train.final_policy == "best" and self.best is not None:
            self.actor.load_state_dict(self.best[2])
            self.ends_with = self.best[1]
        result = self.evaluate(self.train.test_seed)
        if self.out is None:
            return final_evaluation(result, self.ends_with)
        # tensors and JSON only, checksummed, written atomically (`marjam.files.write_tensors`), as every
        # file marjam writes; `marjam.torchrl.algorithms.load_torchrl_run` reads it back, checked
        write_tensors(self.out / TORCHRL_POLICY_NAME,
                      {**self.config_record, "policy_env_steps": self.ends_with, "actor": self.actor.state_dict()})
        return write_eval(self.out, result, self.ends_with)


def prepare(train, algo, scenario):
    """(train, device): `train` checked for a TorchRL learner, its pace (copies, updates per env
    step: None) the scenario's default (`marjam.runs.settings.pace`), torch's threads and seed set."""
    train = check_train_config(train, algo)
    unset = {key: value for key, value in pace(scenario).items() if getattr(train, key) is None}
    train = dataclasses.replace(train, algo=algo, **unset)
    device = torch.device(resolve_device(train.device))
    torch.set_num_threads(train.threads)
    torch.manual_seed(train.seed)
    return train, device
