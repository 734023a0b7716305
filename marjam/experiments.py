"""Experiment grids: scenarios x algorithms x jamming x reward weights x budgets x seeds, one run folder each.

An experiment file (YAML) names the grid; every key but ``name`` has a default:

.. code-block:: yaml

    name: smoke
    scenarios: [approach, extended]      # shipped names or scenario files
    algorithms: [sac-cvae, sac, ddpg, td3, ppo]
    jamming: [true, false]               # false: the non-jamming baseline (Alice trained alone)
    weights: [null, [0.4, 0.6]]          # null: the scenario's own; else [w_secrecy, w_energy]
    budgets: [2000]                      # env steps per run
    seeds: [0, 1]
    train: {envs: 8, eval_every: 1000, eval_episodes: 5}     # TrainConfig fields for every run
    algo_config: {ppo: {rollout_steps: 256}}                  # per-algorithm config fields

Each run trains with `marjam.learning.Trainer` into ``OUT/<run name>/`` (its
``config.json``, ``metrics.jsonl``, ``checkpoint.pt``, ``eval.json``) and, once
finished, writes ``run.json`` (the run's grid point and final evaluation) last
and atomically: a folder with ``run.json`` is a finished run, skipped when the
experiment runs again; a folder without it (a run killed mid-way) is cleared
and run again, so no half-finished run is ever reported.
"""

import json
import os
import shutil
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, fields
from itertools import product
from multiprocessing import get_context
from pathlib import Path

from ruamel.yaml import YAML
from tqdm import tqdm

RUN_MARKER = "run.json"
_KEYS = {"name", "scenarios", "algorithms", "jamming", "weights", "budgets", "seeds", "train", "algo_config"}


class ExperimentError(ValueError):
    """A bad experiment file: the message names the file, the key and the reason."""


@dataclass(frozen=True)
class Run:
    """One point of the grid."""

    scenario: str
    algo: str
    jamming: bool
    weights: tuple | None
    steps: int
    seed: int

    @property
    def name(self):
        stem = Path(self.scenario).stem if self.scenario.endswith((".yaml", ".yml")) else self.scenario
        weights = "" if self.weights is None else f"-w{self.weights[0]:g}_{self.weights[1]:g}"
        return f"{stem}-{self.algo}{'' if self.jamming else '-nojam'}{weights}-n{self.steps}-seed{self.seed}"


@dataclass
class Experiment:
    name: str
    runs: list
    train: dict
    algo_config: dict
    source: str = "<experiment>"


def _list(data, key, default, source, check):
    value = data.get(key, default)
    if not isinstance(value, list) or not value:
        raise ExperimentError(f"{source}: {key}: expected a non-empty list, got {value!r}")
    for item in value:
        reason = check(item)
        if reason:
            raise ExperimentError(f"{source}: {key}: {item!r}: {reason}")
    return value


def experiment_from_dict(data, source="<experiment>"):
    """An `Experiment` from a parsed experiment file, every value checked."""
    from .learning.algorithms import ALGORITHMS
    from .learning.trainer import TrainConfig

    if not isinstance(data, dict):
        raise ExperimentError(f"{source}: expected a mapping at the top level")
    unknown = set(data) - _KEYS
    if unknown:
        raise ExperimentError(f"{source}: unknown key(s) {', '.join(sorted(unknown))}; known: {', '.join(sorted(_KEYS))}")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ExperimentError(f"{source}: name: expected a non-empty string, got {name!r}")

    def weights_ok(w):
        if w is None:
            return None
        if not (isinstance(w, list) and len(w) == 2 and all(isinstance(x, (int, float)) and x >= 0 for x in w)):
            return "expected null or [w_secrecy, w_energy], two non-negative numbers"
        return None

    scenarios = _list(data, "scenarios", ["approach"], source, lambda s: None if isinstance(s, str) else "not a name")
    algorithms = _list(data, "algorithms", ["sac-cvae"], source,
                       lambda a: None if a in ALGORITHMS else f"not one of {', '.join(ALGORITHMS)}")
    jamming = _list(data, "jamming", [True], source, lambda j: None if isinstance(j, bool) else "not true or false")
    weights = _list(data, "weights", [None], source, weights_ok)
    budgets = _list(data, "budgets", [TrainConfig.steps], source,
                    lambda n: None if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else "not a positive integer")
    seeds = _list(data, "seeds", [0], source,
                  lambda s: None if isinstance(s, int) and not isinstance(s, bool) and s >= 0 else "not a seed >= 0")
    train = data.get("train", {}) or {}
    allowed = {f.name for f in fields(TrainConfig)} - {"algo", "steps", "seed"}
    if not isinstance(train, dict) or set(train) - allowed:
        raise ExperimentError(f"{source}: train: keys must be TrainConfig fields ({', '.join(sorted(allowed))}), "
                              f"got {train!r}")
    algo_config = data.get("algo_config", {}) or {}
    for algo, changes in algo_config.items():
        if algo not in ALGORITHMS or not isinstance(changes, dict):
            raise ExperimentError(f"{source}: algo_config: {algo!r}: expected an algorithm name mapping to fields")
        try:
            ALGORITHMS[algo].config(**changes)
        except TypeError as exc:
            raise ExperimentError(f"{source}: algo_config: {algo}: {exc}") from None
    runs = [Run(s, a, j, None if w is None else (float(w[0]), float(w[1])), int(n), int(seed))
            for s, a, j, w, n, seed in product(scenarios, algorithms, jamming, weights, budgets, seeds)]
    return Experiment(name, runs, dict(train), {k: dict(v) for k, v in algo_config.items()}, source)


def load_experiment(path):
    path = Path(path)
    if not path.is_file():
        raise ExperimentError(f"{path}: no such experiment file")
    try:
        data = YAML(typ="safe").load(path.read_text(encoding="utf-8"))
    except Exception as exc:  # ruamel's parse errors have many types
        raise ExperimentError(f"{path}: not valid YAML: {exc}") from None
    return experiment_from_dict(data, source=str(path))


def is_finished(folder):
    return (Path(folder) / RUN_MARKER).is_file()


def train_run(run, folder, train, algo_config):
    """Train one grid point into `folder` (cleared first if a killed run left it half-written);
    returns its final evaluation."""
    import dataclasses

    from .learning.algorithms import algorithm
    from .learning.trainer import Trainer, TrainConfig
    from .scenario import load_scenario

    folder = Path(folder)
    if folder.exists():
        shutil.rmtree(folder)
    scenario = load_scenario(run.scenario)
    if run.weights is not None:
        scenario = scenario.with_weights(*run.weights)
    if not run.jamming:
        scenario = dataclasses.replace(scenario, jamming=False)
    config = TrainConfig(**{**train, "algo": run.algo, "steps": run.steps, "seed": run.seed})
    trainer = Trainer(scenario, config, algo_config=algorithm(run.algo).config(**algo_config.get(run.algo, {})),
                      out=folder, progress=False)
    result = trainer.train()
    marker = folder / RUN_MARKER
    tmp = marker.with_suffix(".tmp")
    tmp.write_text(json.dumps({"run": asdict(run), "name": run.name, "eval": result}, indent=2))
    os.replace(tmp, marker)  # last, and atomic: its presence means the run finished
    return result


def run_experiment(experiment, out, workers=None, progress=True):
    """Run every unfinished run of `experiment` into `out`, `workers` at a time (default: one per
    CPU, at most the runs left); returns {run name: 'skipped' | 'done'}."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    status = {run.name: "skipped" for run in experiment.runs if is_finished(out / run.name)}
    todo = [run for run in experiment.runs if run.name not in status]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    bar = tqdm(total=len(experiment.runs), initial=len(status), unit="run", desc=experiment.name,
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        pending = {pool.submit(train_run, run, out / run.name, experiment.train, experiment.algo_config): run
                   for run in todo}
        while pending:
            bar.set_postfix(running=min(workers, len(pending)), left=len(pending), refresh=True)
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                run = pending.pop(future)
                future.result()  # a failed run fails the experiment, its folder left without run.json
                status[run.name] = "done"
                bar.update(1)
    bar.close()
    return {run.name: status[run.name] for run in experiment.runs}  # in grid order
