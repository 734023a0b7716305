"""Experiment grids: scenarios x algorithms x jamming x reward weights x budgets x seeds (x LSTM
predictor x actor layout), one run folder each, on a local process pool or a Ray cluster.

An experiment file (YAML) names the grid; every key but ``name`` has a default:

.. code-block:: yaml

    name: smoke
    scenarios: [approach, extended]      # shipped names or scenario files
    algorithms: [sac-cvae, sac, ddpg, td3, ppo, greedy]   # learners, or planners (greedy, hover, random)
    jamming: [true, false]               # false: the non-jamming baseline (Alice trained alone)
    weights: [null, [0.4, 0.6]]          # null: the scenario's own; else [w_secrecy, w_energy]
    budgets: [2000]                      # env steps per run (planners are not trained: no budget)
    seeds: [0, 1]
    predictor: [null]                    # null: the algorithm's default (on for SAC-CVAE only); true or
                                         # false: an ablation (SAC + LSTM, SAC-CVAE without it)
    gammas: [null]                       # null: the algorithm's discount (the paper's 0.9); else in (0, 1)
    budget_share: [null]                 # null: the fair-share input where the budget binds; true, false
    actors: [per-agent]                  # per-agent: decentralised execution; joint: one centralised actor
    train: {envs: 8, eval_every: 1000, eval_episodes: 5}     # TrainConfig fields for every run
    algo_config: {ppo: {rollout_steps: 256}}                  # per-algorithm config fields
    grids:                               # optional: more grids, each a product of its own keys,
      - {algorithms: [sac-cvae], weights: [[0.4, 0.6], [0.8, 0.2]]}   # the rest from the top level

The runs are the union of the top-level grid (unless ``grids`` is given, in which case each
entry of ``grids`` is a grid that takes its missing keys from the top level), in order, each
run once.  Each run trains with `marjam.learning.Trainer` into ``OUT/<run name>/`` (its
``config.json``, ``metrics.jsonl``, ``checkpoint.pt``), is evaluated (SPEC 12's protocol) into
``eval.json`` with every evaluation episode kept under ``episodes/`` (`marjam.episodes`), and,
once finished, writes ``run.json`` (the run's grid point, its final evaluation and its training
time) last and atomically: a folder with ``run.json`` is a finished run, skipped when the
experiment runs again; a folder without it (a run killed mid-way) is cleared and run again, so
no half-finished run is ever reported.  A planner (greedy, hover, random) is only evaluated.
"""

import json
import os
import shutil
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, fields
from itertools import product
from multiprocessing import get_context
from pathlib import Path

from ruamel.yaml import YAML
from tqdm import tqdm

RUN_MARKER = "run.json"
PLANNERS = ("greedy", "heuristic", "hover", "random")
"""Policies that need no training: evaluated as they are, beside the learners."""
ACTOR_LAYOUTS = ("per-agent", "joint")
_GRID_KEYS = {"scenarios", "algorithms", "jamming", "weights", "budgets", "seeds", "predictor", "actors", "gammas",
              "budget_share"}
_KEYS = _GRID_KEYS | {"name", "train", "algo_config", "grids"}


class ExperimentError(ValueError):
    """A bad experiment file: the message names the file, the key and the reason."""


@dataclass(frozen=True)
class Run:
    """One point of the grid.  `steps` is 0 for a planner, which is not trained."""

    scenario: str
    algo: str
    jamming: bool
    weights: tuple | None
    steps: int
    seed: int
    predictor: bool | None = None
    """The LSTM predictor on or off; None (resolved at construction) is the algorithm's default."""
    actor: str = "per-agent"
    gamma: float | None = None
    """The discount, or None for the default (`marjam.learning.defaults`)."""
    budget_share: bool | None = None
    """The fair-share input on or off, or None for the default (`marjam.learning.defaults`)."""

    def __post_init__(self):
        if self.predictor is None:
            from .learning.defaults import predictor_default

            object.__setattr__(self, "predictor", predictor_default(self.algo) and self.trained)

    @property
    def trained(self):
        return self.algo not in PLANNERS

    @property
    def predictor_ablated(self):
        """True when the predictor differs from the algorithm's default (an ablation)."""
        from .learning.defaults import predictor_default

        return self.trained and self.predictor != predictor_default(self.algo)

    @property
    def name(self):
        stem = Path(self.scenario).stem if self.scenario.endswith((".yaml", ".yml")) else self.scenario
        weights = "" if self.weights is None else f"-w{self.weights[0]:g}_{self.weights[1]:g}"
        lstm = ("-lstm" if self.predictor else "-nolstm") if self.predictor_ablated else ""
        gamma = "" if self.gamma is None else f"-g{self.gamma:g}"
        share = "" if self.budget_share is None else ("-share" if self.budget_share else "-noshare")
        variant = lstm + ("" if self.actor == "per-agent" else f"-{self.actor}") + gamma + share
        budget = f"-n{self.steps}" if self.trained else ""
        return f"{stem}-{self.algo}{variant}{'' if self.jamming else '-nojam'}{weights}{budget}-seed{self.seed}"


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


def _weights_ok(w):
    if w is None:
        return None
    if not (isinstance(w, list) and len(w) == 2 and all(isinstance(x, (int, float)) and x >= 0 for x in w)):
        return "expected null or [w_secrecy, w_energy], two non-negative numbers"
    return None


def _positive_int(n):
    return None if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else "not a positive integer"


def _grid_runs(data, source):
    """The runs of one grid (a mapping of grid keys, defaults filled in), in product order."""
    from .learning.algorithms import ALGORITHMS
    from .learning.trainer import TrainConfig

    names = (*ALGORITHMS, *PLANNERS)
    scenarios = _list(data, "scenarios", ["approach"], source, lambda s: None if isinstance(s, str) else "not a name")
    algorithms = _list(data, "algorithms", ["sac-cvae"], source,
                       lambda a: None if a in names else f"not one of {', '.join(names)}")
    jamming = _list(data, "jamming", [True], source, lambda j: None if isinstance(j, bool) else "not true or false")
    weights = _list(data, "weights", [None], source, _weights_ok)
    budgets = _list(data, "budgets", [TrainConfig.steps], source, _positive_int)
    seeds = _list(data, "seeds", [0], source,
                  lambda s: None if isinstance(s, int) and not isinstance(s, bool) and s >= 0 else "not a seed >= 0")
    predictor = _list(data, "predictor", [None], source,
                      lambda p: None if p is None or isinstance(p, bool) else "not null, true or false")
    gammas = _list(data, "gammas", [None], source,
                   lambda g: None if g is None or (isinstance(g, (int, float)) and not isinstance(g, bool)
                                                   and 0 < g < 1) else "not null or a discount in (0, 1)")
    shares = _list(data, "budget_share", [None], source,
                   lambda b: None if b is None or isinstance(b, bool) else "not null, true or false")
    actors = _list(data, "actors", ["per-agent"], source,
                   lambda a: None if a in ACTOR_LAYOUTS else f"not one of {', '.join(ACTOR_LAYOUTS)}")
    runs = []
    for s, a, j, w, n, seed, p, layout, g, b in product(scenarios, algorithms, jamming, weights, budgets, seeds,
                                                        predictor, actors, gammas, shares):
        w = None if w is None else (float(w[0]), float(w[1]))
        if a in PLANNERS:  # not trained: one run per point, whatever the budget and learner settings
            n, p, layout, g, b = 0, False, "per-agent", None, None
        runs.append(Run(s, a, j, w, int(n), int(seed), p, layout, None if g is None else float(g), b))
    return runs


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
    train = data.get("train", {}) or {}
    allowed = {f.name for f in fields(TrainConfig)} - {"algo", "steps", "seed", "predictor", "actor", "budget_share"}
    if not isinstance(train, dict) or set(train) - allowed:
        raise ExperimentError(f"{source}: train: keys must be TrainConfig fields ({', '.join(sorted(allowed))}), "
                              f"got {train!r} (the predictor, actor layout and fair-share input are grid keys: predictor, actors, budget_share)")
    algo_config = data.get("algo_config", {}) or {}
    for algo, changes in algo_config.items():
        if algo not in ALGORITHMS or not isinstance(changes, dict):
            raise ExperimentError(f"{source}: algo_config: {algo!r}: expected an algorithm name mapping to fields")
        try:
            ALGORITHMS[algo].config(**changes)
        except TypeError as exc:
            raise ExperimentError(f"{source}: algo_config: {algo}: {exc}") from None
    top = {k: v for k, v in data.items() if k in _GRID_KEYS}
    grids = data.get("grids")
    if grids is None:
        runs = _grid_runs(top, source)
    else:
        if not isinstance(grids, list) or not grids:
            raise ExperimentError(f"{source}: grids: expected a non-empty list of grids, got {grids!r}")
        runs = []
        for i, grid in enumerate(grids):
            where = f"{source}: grids[{i}]"
            if not isinstance(grid, dict) or set(grid) - _GRID_KEYS:
                raise ExperimentError(f"{where}: expected a mapping of grid keys ({', '.join(sorted(_GRID_KEYS))}), "
                                      f"got {grid!r}")
            runs += _grid_runs({**top, **grid}, where)
    unique = list(dict.fromkeys(runs))  # a point shared by two grids runs once
    return Experiment(name, unique, dict(train), {k: dict(v) for k, v in algo_config.items()}, source)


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


def run_scenario(run):
    """The scenario `run` plays: its file or shipped name, with the run's weights and jamming."""
    import dataclasses

    from .scenario import load_scenario

    scenario = load_scenario(run.scenario)
    if run.weights is not None:
        scenario = scenario.with_weights(*run.weights)
    if not run.jamming:
        scenario = dataclasses.replace(scenario, jamming=False)
    return scenario


def train_run(run, folder, train, algo_config):
    """Train (a learner) or take (a planner) one grid point's policy into `folder` (cleared first
    if a killed run left it half-written), evaluate it with its episodes kept; returns its
    final evaluation."""
    import torch

    from .episodes import EpisodeRecorder, save_episode
    from .evaluation import evaluate
    from .learning.defaults import algo_config_for
    from .learning.trainer import TrainConfig, Trainer
    from .policies import make_policy

    folder = Path(folder)
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    scenario = run_scenario(run)
    config = TrainConfig(**{**train, "algo": run.algo, "steps": max(run.steps, 1), "seed": run.seed,
                            "predictor": run.predictor, "actor": run.actor, "budget_share": run.budget_share})
    torch.set_num_threads(config.threads)
    started = time.perf_counter()
    if run.trained:
        trainer = Trainer(scenario, config, algo_config=algo_config_for(run.algo, algo_config.get(run.algo), gamma=run.gamma),
                          out=folder, progress=False)
        trainer.train()
        policy = trainer.policy()
    else:
        policy, scenario = make_policy(run.algo, scenario, seed=run.seed)
    train_s = time.perf_counter() - started
    recorder = EpisodeRecorder()
    result = evaluate(scenario, policy, config.eval_episodes, config.test_seed, progress=False, recorder=recorder)
    for episode in recorder.episodes:
        save_episode(episode, folder / "episodes")
    (folder / "eval.json").write_text(json.dumps(result, indent=2))
    marker = folder / RUN_MARKER
    tmp = marker.with_suffix(".tmp")
    tmp.write_text(json.dumps({"run": asdict(run), "name": run.name, "train_s": round(train_s, 2),
                               "eval": result}, indent=2))
    os.replace(tmp, marker)  # last, and atomic: its presence means the run finished
    return result


class RayPool:
    """The `submit` / context-manager face of a process pool, on Ray tasks.

    `address` None starts a local Ray in this process (``num_cpus`` = `workers`) and stops it
    on exit; otherwise it joins that cluster (``"auto"``, ``"ray://head:10001"``) and leaves it
    running.  Each run is one task of one CPU; its folder is written by the worker that runs
    it, so on a multi-node cluster the results folder must be storage every node sees.
    """

    def __init__(self, address=None, workers=None):
        try:
            import ray
        except ImportError:
            raise RuntimeError("--ray needs Ray: pip install 'marjam[ray]'") from None
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            options = {"num_cpus": workers} if address is None else {"address": address}
            ray.init(**options, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
        self._tasks = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._started:
            self._ray.shutdown()

    def submit(self, fn, *args):
        """`fn(*args)` as a one-CPU Ray task; a `concurrent.futures.Future` of its result."""
        if fn not in self._tasks:
            self._tasks[fn] = self._ray.remote(num_cpus=1)(fn)
        return self._tasks[fn].remote(*args).future()


def run_experiment(experiment, out, workers=None, progress=True, ray_address=None, use_ray=False):
    """Run every unfinished run of `experiment` into `out`, `workers` at a time (default: one per
    CPU, at most the runs left), on a local process pool, or with `use_ray` on Ray (a local one
    when `ray_address` is None); returns {run name: 'skipped' | 'done'} in grid order."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    status = {run.name: "skipped" for run in experiment.runs if is_finished(out / run.name)}
    todo = [run for run in experiment.runs if run.name not in status]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    bar = tqdm(total=len(experiment.runs), initial=len(status), unit="run", desc=experiment.name,
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    pool = (RayPool(ray_address, workers) if use_ray
            else ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")))
    with pool:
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
    bar.set_postfix(running=0, left=0, refresh=True)  # end on the final state, not the last one waited on
    bar.close()
    return {run.name: status[run.name] for run in experiment.runs}
