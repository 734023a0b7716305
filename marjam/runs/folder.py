"""The run folder, written once for every trainer: its files' names, the ``config.json`` record,
the ``metrics.jsonl`` line and file, and the ``eval.json`` shape.

`marjam.learning.Trainer` and the TorchRL learners (`marjam.torchrl.training`) both write through
it, so their folders read the same (`marjam.analysis.results` reads either).  Each JSON record
carries its checksum and every file is written atomically (`marjam.files`).
"""

import json
from dataclasses import asdict
from pathlib import Path

from ..files import atomic_write, read_jsonl, write_json

CONFIG_NAME = "config.json"
"""The run's settings: training, algorithm and scenario (`write_config`)."""
METRICS_NAME = "metrics.jsonl"
"""One line per periodic evaluation on the validation seeds (`metrics_line`)."""
EVAL_NAME = "eval.json"
"""The final evaluation on the test seeds, with the env step of the policy evaluated (`write_eval`)."""
RUN_RECORD_NAME = "run.json"
"""Written last by an experiment's run (`marjam.experiments`): a folder with it is a finished run."""
CHECKPOINT_NAME = "checkpoint.pt"
"""The latest checkpoint of a run: what ``--resume`` continues from (`marjam.learning.checkpoint`)."""
BEST_NAME = "best.pt"
"""The model whose evaluation on the validation seeds was the run's highest (no loop state)."""
REPLAY_NAME = "replay_buffer.safetensors"
"""An off-policy run's replay buffer, saved beside its checkpoint for an exact resume."""
TORCHRL_POLICY_NAME = "torchrl_policy.pt"
"""A TorchRL learner's actors' weights, in place of a checkpoint (`marjam.torchrl.algorithms`)."""
TENSORBOARD_FOLDER = "tensorboard"
"""The run's TensorBoard log (`marjam.learning.callbacks.TensorBoardLog`)."""
TRAINER_STATE = (CONFIG_NAME, METRICS_NAME, CHECKPOINT_NAME, BEST_NAME, REPLAY_NAME, TENSORBOARD_FOLDER)
"""What a stopped run continues from: the rest of its folder (its evaluation's files, anything a
kill left half-written) is cleared before it does (`marjam.experiments.train_run`)."""

EPISODE_MEANS = ("episode_reward", "episode_secrecy_rate")
"""The first entries of a metrics line's ``train``: the means of the latest training episodes'
totals (None where none has ended, or where the trainer does not count it); the learner's
statistics follow them."""


def write_config(folder, train, algorithm, scenario):
    """``config.json``: `train` (the `TrainConfig` dataclass), `algorithm` (a mapping of the
    algorithm's settings) and `scenario` (a `Scenario`); returns the record written."""
    record = {"train": asdict(train), "algorithm": dict(algorithm), "scenario": scenario.to_dict()}
    write_json(Path(folder) / CONFIG_NAME, record)
    return record


def metrics_line(env_steps, updates, episodes, wall_s, eval_s, train, metrics):
    """One ``metrics.jsonl`` line: the run's counts at an evaluation (`env_steps` summed over the
    copies, gradient `updates`, finished training `episodes`), its seconds so far (`wall_s`, of
    which `eval_s` evaluating), `train` ({name: value}: the `EPISODE_MEANS`, absent ones None,
    then the learner's statistics) and `metrics` (the evaluation's, `marjam.evaluation.evaluate`'s
    ``metrics``)."""
    means = {key: train.get(key) for key in EPISODE_MEANS}
    statistics = {key: float(value) for key, value in train.items() if key not in EPISODE_MEANS}
    return {"env_steps": env_steps, "updates": updates, "episodes": episodes,
            "wall_s": round(wall_s, 2), "eval_s": round(eval_s, 2),
            "train": {**means, **statistics}, "eval": dict(metrics)}


def json_line(line):
    """A metrics line as one line of JSON (no NaN or infinity: JSON has none)."""
    return json.dumps(line, allow_nan=False)


def write_metrics(folder, lines):
    """``metrics.jsonl`` rewritten whole from `lines`, atomically: a crash leaves no line doubled
    or half-written (a resumed run rewrites it from its checkpoint's lines)."""
    atomic_write(Path(folder) / METRICS_NAME, "".join(json_line(line) + "\n" for line in lines))


def read_metrics(folder):
    """The lines of a run folder's ``metrics.jsonl`` (none where it has no such file)."""
    path = Path(folder) / METRICS_NAME
    return read_jsonl(path, "metrics file", required=("env_steps",)) if path.is_file() else []


def final_evaluation(result, policy_env_steps):
    """``eval.json``'s record: the evaluation `result` (`marjam.evaluation.evaluate`'s) and
    ``policy_env_steps``, the env step the evaluated policy was met at (its best evaluation's, or
    where training stopped: `TrainConfig.final_policy`; 0 for a policy that no training made)."""
    return {**result, "policy_env_steps": int(policy_env_steps)}


def write_eval(folder, result, policy_env_steps):
    """``eval.json`` (`final_evaluation`); returns the record written."""
    record = final_evaluation(result, policy_env_steps)
    write_json(Path(folder) / EVAL_NAME, record)
    return record
