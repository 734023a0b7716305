"""Experiment grids: scenarios x algorithms x jamming x reward weights x budgets x seeds (x LSTM
predictor x actor layout), one run folder each, on a local process pool or a Ray cluster.

An experiment file (YAML) names the grid; every key but ``name`` has a default:

.. code-block:: yaml

    name: smoke
    preset: null                         # null: the defaults; paper: the paper's settings (under train
                                         # and algo_config, which win), `marjam.learning.presets`
    config: null                         # or a training config file (`marjam tune` writes one): its
                                         # train and algo_config under the file's own; not with preset
    scenarios: [approach, extended]      # shipped names or scenario files
    algorithms: [sac-cvae, sac, ddpg, td3, ppo, greedy]   # learners, or planners (greedy, hover, random);
                                         # torchrl-mappo, torchrl-masac: TorchRL's (`marjam.torchrl`)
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

**Checked whole, at load.**  `load_experiment` validates the file with the one typed validator
(`marjam.validation.parse_config`): the top level as an `ExperimentFile`, each entry of
``grids`` as a `Grid` taking its missing keys from the top level, ``train`` against
`TrainConfig` (the fields that are grid keys, algo, steps, seed, predictor, actor and
budget_share, are refused there), each ``algo_config`` entry against its algorithm's config.
Then, still before anything runs, every scenario is loaded (a relative file path is read from
the working directory), the run's weights and jamming applied, and every run folder named.  Any
refusal is an `ExperimentError` (exit 2 from the command line) naming the file and the key.

**The runs** are the union of the top-level grid (unless ``grids`` is given, in which case each
entry of ``grids`` is a grid that takes its missing keys from the top level), in order.  A point
two overlapping grids both hold is the same run and runs once; but a value listed twice in one
list, and two *different* entries that come to the same run (``scenarios: [approach,
approach.yaml]``: two spellings of one scenario), are refused, the message naming both.

**A run folder** is named ``<readable name>-<identity>``: the readable name (`Run.name`, e.g.
``approach-sac-cvae-n10000-seed0``, made path-safe) and the first 8 hex digits of the run's
identity, the SHA-256 of its whole configuration (`run_identity`): its grid point but for the
scenario's spelling, the scenario's content after weights and jamming, the ``train`` fields the
file sets and the algorithm's resolved config.  Two scenario files of the same name but
different content so get different folders, and a changed config a new folder, never a stale one.

Each run trains with `marjam.learning.Trainer` into its folder (``config.json``,
``metrics.jsonl``, ``checkpoint.pt``), is evaluated (SPEC 12's protocol) into ``eval.json`` with
every evaluation episode kept under ``episodes/`` (`marjam.episodes`), and, once finished,
writes ``run.json`` (the grid point, its identity and recorded configuration, its final
evaluation and its training time) last; both JSON files are checksummed and written atomically
(`marjam.files`).  A folder with ``run.json`` is a finished run, skipped when the experiment
runs again; a folder without it (a run killed mid-way) is cleared and run again, so no
half-finished run is ever reported.  A planner (greedy, heuristic, hover, random) is only
evaluated.

The results folder is checked (a folder, creatable, writable) before the first run starts.
The pool's workers die with the main process, even a ``kill -9`` of it, and ignore Ctrl-C:
Ctrl-C in the main process cancels the queued runs at once and stops the running ones, whose
folders (without ``run.json``) the next run of the experiment redoes.
"""

import dataclasses
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from functools import cache
from itertools import product
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Literal

from ruamel.yaml import YAML
from tqdm import tqdm

from .errors import InvalidConfig, InvalidInput
from .files import atomic_write, check_output_dir, content_digest, path_safe
from .validation import parse_config, setting, shown

RUN_MARKER = "run.json"
EVAL_FILE = "eval.json"
PLANNERS = ("greedy", "heuristic", "hover", "random")
"""Policies that need no training: evaluated as they are, beside the learners."""
EXTERNAL_LEARNERS = ("torchrl-mappo", "torchrl-masac")
"""Learners of other libraries, trained through `marjam.torchrl` into the same run folders
(``pip install 'marjam[torchrl]'``); they read the raw observations and the state (no LSTM
predictor, joint actor or fair-share input)."""
_GRID_KEYS = ("scenarios", "algorithms", "jamming", "weights", "budgets", "seeds", "predictor", "actors", "gammas",
              "budget_share")
_KEYS = ("name", "preset", "config", *_GRID_KEYS, "train", "algo_config", "grids")
GRID_TRAIN_FIELDS = {"algo": "algorithms", "steps": "budgets", "seed": "seeds", "predictor": "predictor",
                     "actor": "actors", "budget_share": "budget_share"}
"""`TrainConfig` fields an experiment sets per run, with the grid key that sets them."""
IDENTITY_DIGITS = 8
"""Hex digits of the identity in a run folder's name."""
_GRID_HINTS = {
    "scenarios": "a non-empty list of shipped scenario names or scenario files",
    "algorithms": "a non-empty list of algorithms (learners or planners)",
    "jamming": "a non-empty list of true or false",
    "weights": "a non-empty list, each null (the scenario's own weights) or [w_secrecy, w_energy], two numbers >= 0",
    "budgets": "a non-empty list of budgets in env steps, integers >= 1",
    "seeds": "a non-empty list of seeds, integers >= 0",
    "predictor": "a non-empty list of null (the algorithm's default), true or false",
    "actors": "a non-empty list of per-agent or joint",
    "gammas": "a non-empty list, each null (the algorithm's discount) or a discount in (0, 1)",
    "budget_share": "a non-empty list of null (on where the budget binds), true or false",
}
_SAFE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*")


class ExperimentError(InvalidInput):
    """A bad experiment file or results folder: the message names the file, the key and the reason."""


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
        """The run's readable name (path-safe): scenario, algorithm, what differs from the
        defaults, budget and seed.  Its folder adds the identity (`PlannedRun.folder`)."""
        stem = Path(self.scenario).stem if self.scenario.endswith((".yaml", ".yml")) else self.scenario
        weights = "" if self.weights is None else f"-w{self.weights[0]:g}_{self.weights[1]:g}"
        lstm = ("-lstm" if self.predictor else "-nolstm") if self.predictor_ablated else ""
        gamma = "" if self.gamma is None else f"-g{self.gamma:g}"
        share = "" if self.budget_share is None else ("-share" if self.budget_share else "-noshare")
        variant = lstm + ("" if self.actor == "per-agent" else f"-{self.actor}") + gamma + share
        budget = f"-n{self.steps}" if self.trained else ""
        return path_safe(f"{path_safe(stem)}-{self.algo}{variant}{'' if self.jamming else '-nojam'}{weights}{budget}"
                         f"-seed{self.seed}")


@dataclass(frozen=True)
class PlannedRun:
    """A run as the loaded experiment holds it: its point, resolved scenario and config, and folder."""

    run: Run
    identity: str
    """`run_identity`: the SHA-256 (hex) of the run's whole configuration."""
    scenario: Any
    """The `Scenario` it plays: its file or shipped scenario with the run's weights and jamming."""
    algo_config: Any
    """The algorithm's resolved config (a dataclass); None for a planner."""
    entry: str = ""
    """Where the file lists its scenario, for messages: ``grids[2].scenarios[0] 'approach'``."""

    @property
    def folder(self):
        """The run folder's name: the readable name, then the identity's first hex digits."""
        return f"{self.run.name}-{self.identity[:IDENTITY_DIGITS]}"


@dataclass
class Experiment:
    """A loaded experiment file: every run planned, in grid order."""

    name: str
    plans: list
    """`PlannedRun`, one per run, in grid order."""
    train: dict
    """The `TrainConfig` fields the file sets (validated)."""
    algo_config: dict
    """{algorithm: the config fields the file sets (validated)}."""
    source: str = "<experiment>"

    @property
    def runs(self):
        """The grid points (`Run`), in grid order."""
        return [plan.run for plan in self.plans]

    @property
    def folders(self):
        """The run folders' names, in grid order."""
        return [plan.folder for plan in self.plans]


# --- the file's schema ---------------------------------------------------------


@cache
def schema():
    """(Grid, ExperimentFile): the dataclasses an experiment file is parsed into.

    Built on first use (they name the algorithms and the default budget, which come from the
    learning package and its torch import).  `Grid` is one grid's keys, each a list of values;
    `ExperimentFile` is the top level: `name` and the top-level grid."""
    from .learning.actors import ACTOR_LAYOUTS
    from .learning.algorithms import ALGORITHMS
    from .learning.trainer import TrainConfig

    algo_name = Literal[(*ALGORITHMS, *EXTERNAL_LEARNERS, *PLANNERS)]
    actor_layout = Literal[ACTOR_LAYOUTS]

    @dataclass(frozen=True, kw_only=True)
    class Grid:
        """One grid: each key a non-empty list of the values it takes."""

        scenarios: tuple[str, ...] = setting(("approach",), nonempty=True)
        algorithms: tuple[algo_name, ...] = setting(("sac-cvae",), nonempty=True)
        jamming: tuple[bool, ...] = setting((True,), nonempty=True)
        weights: tuple[tuple[float, float] | None, ...] = setting((None,), nonempty=True, ge=0)
        budgets: tuple[int, ...] = setting((TrainConfig.steps,), nonempty=True, ge=1)
        seeds: tuple[int, ...] = setting((0,), nonempty=True, ge=0)
        predictor: tuple[bool | None, ...] = setting((None,), nonempty=True)
        actors: tuple[actor_layout, ...] = setting(("per-agent",), nonempty=True)
        gammas: tuple[float | None, ...] = setting((None,), nonempty=True, gt=0, lt=1)
        budget_share: tuple[bool | None, ...] = setting((None,), nonempty=True)

    @dataclass(frozen=True, kw_only=True)
    class ExperimentFile(Grid):
        """An experiment file's top level (``train``, ``algo_config`` and ``grids`` are parsed
        against `TrainConfig`, the algorithms' configs and `Grid`)."""

        name: str = setting(dataclasses.MISSING, nonempty=True)

    return Grid, ExperimentFile


def _parse_grid(cls, data, source, default=None, path=""):
    """`data` parsed into `cls` (`Grid` or `ExperimentFile`), a refusal of a grid key saying
    what the key holds."""
    grid_cls = schema()[0]
    for key in _GRID_KEYS:
        if key in data:
            try:
                parse_config(grid_cls, {key: data[key]}, source, default=default, error=ExperimentError, path=path)
            except ExperimentError as exc:
                raise ExperimentError(f"{exc} ({'.'.join(filter(None, (path, key)))}: {_GRID_HINTS[key]})") from None
    return parse_config(cls, data, source, default=default, error=ExperimentError, path=path)


def _parse_train(train, source):
    """The ``train`` mapping: TrainConfig fields, validated; {field: value} of those it sets."""
    from .learning.trainer import TrainConfig

    if train is None:
        return {}
    if not isinstance(train, dict):
        raise ExperimentError(f"{source}: train: {shown(train)}: expected a mapping of TrainConfig fields, "
                              f"got {type(train).__name__}")
    allowed = [f.name for f in dataclasses.fields(TrainConfig) if f.name not in GRID_TRAIN_FIELDS]
    for key in train:
        if key in GRID_TRAIN_FIELDS:
            raise ExperimentError(f"{source}: train.{key}: {shown(train[key])}: a grid key, not a train field: "
                                  f"set it with the experiment's `{GRID_TRAIN_FIELDS[key]}` list (the grid keys "
                                  f"{', '.join(_GRID_KEYS)} vary per run)")
        if key not in allowed:
            raise ExperimentError(f"{source}: train.{key}: {shown(train[key])}: not a TrainConfig field; "
                                  f"train takes {', '.join(allowed)}")
    parsed = parse_config(TrainConfig, train, source, error=ExperimentError, path="train")
    return {key: getattr(parsed, key) for key in train}


def _parse_algo_config(algo_config, source):
    """The ``algo_config`` mapping: {algorithm: its config fields}, each validated against the
    algorithm's config; {algorithm: {field: value}} of those it sets."""
    from .learning.algorithms import ALGORITHMS

    if algo_config is None:
        return {}
    if not isinstance(algo_config, dict):
        raise ExperimentError(f"{source}: algo_config: {shown(algo_config)}: expected a mapping of algorithm "
                              f"names to config fields, got {type(algo_config).__name__}")
    out = {}
    for algo, changes in algo_config.items():
        path = f"algo_config.{algo}"
        if algo not in ALGORITHMS and algo not in EXTERNAL_LEARNERS:
            why = "a planner, which has no config" if algo in PLANNERS else "not a learning algorithm"
            raise ExperimentError(f"{source}: {path}: {shown(changes)}: {why}; algo_config takes "
                                  f"{', '.join((*ALGORITHMS, *EXTERNAL_LEARNERS))}")
        changes = {} if changes is None else changes
        if not isinstance(changes, dict):
            raise ExperimentError(f"{source}: {path}: {shown(changes)}: expected a mapping of {algo}'s config fields")
        if algo in EXTERNAL_LEARNERS:
            config_class, defaults = _external(algo, f"{source}: {path}").config_class, {}
        else:
            config_class, defaults = ALGORITHMS[algo].agent_class.config_class, ALGORITHMS[algo].defaults
        parsed = parse_config(config_class, {**defaults, **changes}, source, error=ExperimentError, path=path)
        out[algo] = {key: getattr(parsed, key) for key in changes}
    return out


def _merged(under, over):
    """Two (train, algo_config) pairs as one, `over`'s value winning wherever both give one."""
    algos = {**under[1], **over[1]}
    return ({**under[0], **over[0]}, {algo: {**under[1].get(algo, {}), **over[1].get(algo, {})} for algo in algos})


def _external(algo, where):
    """The `marjam.torchrl` learner named `algo`; refused (`ExperimentError`, naming `where`) when
    TorchRL is not installed."""
    try:
        from .torchrl.algorithms import EXTERNAL_ALGORITHMS
    except ImportError as exc:
        raise ExperimentError(f"{where}: {algo}: {exc}") from None
    return EXTERNAL_ALGORITHMS[algo]


def _with_preset(name, train, algo_config, source):
    """(train, algo_config) with the named preset's fields (`marjam.learning.presets`) under the
    file's own: the file's value wins where it gives one."""
    from .runs.settings import preset

    try:
        chosen = preset(name)
    except InvalidInput as exc:
        raise ExperimentError(f"{source}: preset: {exc}") from None
    return _merged((chosen.train, chosen.algorithm), (train, algo_config))


def _check_repeats(grid, origin, source):
    for key in _GRID_KEYS:
        seen = {}
        for i, value in enumerate(getattr(grid, key)):
            if value in seen:
                raise ExperimentError(f"{source}: {origin[key]}[{i}]: {shown(value)}: listed twice (also "
                                      f"{origin[key]}[{seen[value]}]): each value of a grid key gives its own runs")
            seen[value] = i


# --- planning: scenarios, configs, identities ------------------------------------


def run_identity(run, scenario, train, algo_config):
    """The SHA-256 (hex) of a run's whole configuration: its grid point but for the scenario's
    spelling (`run.scenario`, a name or a path), the content of the scenario it plays (weights
    and jamming applied), the ``train`` fields the experiment sets and the algorithm's resolved
    config (None for a planner).  A field the file leaves to its default is not part of it."""
    point = {k: v for k, v in asdict(run).items() if k != "scenario"}
    body = {"run": point, "scenario": scenario.to_dict(), "train": dict(sorted(train.items())),
            "algo_config": None if algo_config is None else asdict(algo_config)}
    return content_digest(body)


class _Planner:
    """Resolves the grid points of one experiment into `PlannedRun`s, each scenario loaded once."""

    def __init__(self, source, train, algo_config):
        self.source, self.train, self.algo_config = source, train, algo_config
        self.loaded, self.scenarios, self.configs = {}, {}, {}

    def scenario(self, spec, weights, jamming, where):
        from .scenario import load_scenario

        if spec not in self.loaded:
            label = where[0]
            if not spec.strip():
                raise ExperimentError(f"{self.source}: {label}: {spec!r}: expected a shipped scenario name or a "
                                      "scenario file, got an empty string")
            try:
                self.loaded[spec] = load_scenario(spec)
            except (InvalidInput, OSError) as exc:  # the message names the spec (the file) and the key
                raise ExperimentError(f"{self.source}: {label}: {exc}") from None
        key = (spec, weights, jamming)
        if key not in self.scenarios:
            try:
                self.scenarios[key] = self.loaded[spec].changed(weights, jamming)
            except InvalidInput as exc:  # only the weights can be refused
                raise ExperimentError(f"{self.source}: {where[2]}: {shown(list(weights))}: {exc}") from None
        return self.scenarios[key]

    def config(self, run):
        from .learning.defaults import algo_config_for

        if not run.trained:
            return None
        if run.algo in EXTERNAL_LEARNERS:
            return self.external_config(run)
        key = (run.algo, run.gamma)
        if key not in self.configs:
            try:
                self.configs[key] = algo_config_for(run.algo, self.algo_config.get(run.algo), gamma=run.gamma)
            except InvalidConfig as exc:
                raise ExperimentError(f"{self.source}: algo_config.{run.algo} (gamma {run.gamma}): {exc}") from None
        return self.configs[key]

    def external_config(self, run):
        """A `marjam.torchrl` learner's config; a run asking it for what only marjam's trainer has is refused."""
        asked = [f"{key} {shown(value)}" for key, value, default in (
            ("predictor", run.predictor, False), ("actors", run.actor, "per-agent"),
            ("budget_share", run.budget_share, None)) if value != default]
        if asked:
            raise ExperimentError(f"{self.source}: run {run.name}: {run.algo} reads each agent's raw observation "
                                  f"and the state, without the LSTM predictor, a joint actor or the fair-share "
                                  f"input: {', '.join(asked)} cannot apply; leave them at their defaults for it")
        key = (run.algo, run.gamma)
        if key not in self.configs:
            fields = {**self.algo_config.get(run.algo, {}), **({} if run.gamma is None else {"gamma": run.gamma})}
            try:
                self.configs[key] = _external(run.algo, self.source).config(self.source, **fields)
            except InvalidConfig as exc:
                raise ExperimentError(f"{self.source}: algo_config.{run.algo} (gamma {run.gamma}): {exc}") from None
        return self.configs[key]

    def plan(self, run, where):
        scenario = self.scenario(run.scenario, run.weights, run.jamming, where)
        config = self.config(run)
        entry = f"{where[0]} {shown(run.scenario)}"
        return PlannedRun(run, run_identity(run, scenario, self.train, config), scenario, config, entry)


def _grid_plans(grid, origin, planner, source):
    """The planned runs of one parsed grid, in product order."""
    _check_repeats(grid, origin, source)
    plans = []
    axes = [list(enumerate(getattr(grid, key))) for key in _GRID_KEYS]
    for combo in product(*axes):
        ((scenario_index, scenario), (_, algo), (_, jamming), (weights_index, weights), (_, steps), (_, seed),
         (_, predictor), (_, actor), (_, gamma), (_, budget_share)) = combo
        if algo in PLANNERS:  # not trained: one run per point, whatever the budget and learner settings
            steps, predictor, actor, gamma, budget_share = 0, False, "per-agent", None, None
        run = Run(scenario, algo, jamming, weights, steps, seed, predictor, actor, gamma, budget_share)
        where = (f"{origin['scenarios']}[{scenario_index}]", scenario, f"{origin['weights']}[{weights_index}]")
        plans.append(planner.plan(run, where))
    return plans


def experiment_from_dict(data, source="<experiment>"):
    """An `Experiment` from a parsed experiment file, checked whole (see the module): every value
    validated, every scenario resolved, every run folder named, duplicates refused."""
    grid_cls, file_cls = schema()
    if not isinstance(data, dict):
        raise ExperimentError(f"{source}: expected a mapping with keys {', '.join(_KEYS)} at the top level, "
                              f"got {'an empty file' if data is None else type(data).__name__}")
    for key in data:
        if key not in _KEYS:
            raise ExperimentError(f"{source}: {key}: {shown(data[key])}: unknown key; known keys: "
                                  f"{', '.join(_KEYS)}")
    head = _parse_grid(file_cls, {k: v for k, v in data.items() if k == "name" or k in _GRID_KEYS}, source)
    if not _SAFE_NAME.fullmatch(head.name):
        raise ExperimentError(f"{source}: name: {shown(head.name)}: must be a plain folder name (letters, digits, "
                              "'.', '_' and '-', not starting with '.'): it names the results folder results/NAME")
    train, algo_config = _with_preset(data.get("preset"), _parse_train(data.get("train"), source),
                                      _parse_algo_config(data.get("algo_config"), source), source)
    if data.get("config") is not None:
        if data.get("preset") is not None:
            raise ExperimentError(f"{source}: config: {shown(data['config'])}: a config file and a preset both "
                                  "set the runs' settings: name the preset in the config file, or drop one")
        if not isinstance(data["config"], str):
            raise ExperimentError(f"{source}: config: {shown(data['config'])}: expected the path of a training "
                                  "config file")
        train, algo_config = _merged(load_training_config(data["config"]), (train, algo_config))
    top = grid_cls(**{key: getattr(head, key) for key in _GRID_KEYS})
    grids = data.get("grids")
    if grids is None:
        parsed = [(top, {key: key for key in _GRID_KEYS})]
    else:
        if not isinstance(grids, list) or not grids:
            raise ExperimentError(f"{source}: grids: {shown(grids)}: expected a non-empty list of grids "
                                  f"(mappings of grid keys: {', '.join(_GRID_KEYS)})")
        parsed = []
        for i, grid in enumerate(grids):
            path = f"grids[{i}]"
            if grid is None:
                grid = {}
            if not isinstance(grid, dict):
                raise ExperimentError(f"{source}: {path}: {shown(grid)}: expected a mapping of grid keys "
                                      f"({', '.join(_GRID_KEYS)})")
            parsed.append((_parse_grid(grid_cls, grid, source, default=top, path=path),
                           {key: f"{path}.{key}" if key in grid else key for key in _GRID_KEYS}))
    planner = _Planner(source, train, algo_config)
    plans, seen = [], {}
    for grid, origin in parsed:
        for plan in _grid_plans(grid, origin, planner, source):
            if plan.identity in seen:
                first = seen[plan.identity]
                if first.run == plan.run:
                    continue  # the same point in two overlapping grids: one run
                raise ExperimentError(
                    f"{source}: {first.entry} and {plan.entry} are the same scenario (identical content): "
                    f"the run {plan.run.name} would be run twice under two names; list the scenario once")
            seen[plan.identity] = plan
            plans.append(plan)
    return Experiment(head.name, plans, train, algo_config, source)


def _read_yaml(path, what):
    """The plain data of the YAML file at `path` (a safe load: no tags, no code), or an
    `ExperimentError` naming the file and, for a syntax error, the line."""
    from ruamel.yaml.error import MarkedYAMLError, YAMLError

    path = Path(path)
    if not path.is_file():
        raise ExperimentError(f"{path}: no such {what}" + (" (a folder)" if path.is_dir() else ""))
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ExperimentError(f"{path}: cannot read the {what}: {getattr(exc, 'strerror', None) or exc}") \
            from None
    try:
        return YAML(typ="safe").load(text)
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ExperimentError(f"{path}: {where}not valid YAML: {exc.problem or exc.context or 'syntax error'}") \
            from None
    except (YAMLError, ValueError, TypeError, RecursionError) as exc:  # ruamel's errors have many types
        raise ExperimentError(f"{path}: not valid YAML: {shown(str(exc))}") from None


def load_experiment(path):
    """The experiment file at `path`, checked whole (`experiment_from_dict`)."""
    return experiment_from_dict(_read_yaml(path, "experiment file"), source=str(path))


# --- training config files ------------------------------------------------------

TRAINING_CONFIG_KEYS = ("preset", "train", "algo_config")


def training_config_from_dict(data, source="<config>"):
    """(train, algo_config) of a training config file's data, validated as an experiment file's
    keys of the same names: a preset's fields (``preset``, optional) under the file's ``train``
    (`TrainConfig` fields) and ``algo_config`` ({algorithm: its config fields})."""
    if not isinstance(data, dict):
        raise ExperimentError(f"{source}: expected a mapping with keys {', '.join(TRAINING_CONFIG_KEYS)}, got "
                              f"{'an empty file' if data is None else type(data).__name__}")
    for key in data:
        if key not in TRAINING_CONFIG_KEYS:
            raise ExperimentError(f"{source}: {key}: {shown(data[key])}: unknown key; a training config file "
                                  f"takes {', '.join(TRAINING_CONFIG_KEYS)}")
    return _with_preset(data.get("preset"), _parse_train(data.get("train"), source),
                        _parse_algo_config(data.get("algo_config"), source), source)


def load_training_config(path):
    """(train, algo_config) of the training config file at `path` (`training_config_from_dict`):
    what ``marjam train --config FILE`` and an experiment file's ``config: FILE`` start from, and
    what ``marjam tune`` writes."""
    return training_config_from_dict(_read_yaml(path, "training config file"), source=str(path))


def write_training_config(path, train, algo_config, comment):
    """Write a training config file (`load_training_config` reads it back), `comment` (lines)
    at its head saying where it came from."""
    from io import StringIO

    yaml = YAML(typ="safe", pure=True)
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump({"train": _plain(train), "algo_config": _plain(algo_config)}, text)
    head = "".join(f"# {line}\n" if line else "#\n" for line in comment.splitlines())
    atomic_write(path, (head + text.getvalue()).encode("utf-8"))


def settings_text(settings):
    """{setting: value} as one line, floats to 3 significant digits: "lr 0.000366, envs 32"."""
    return ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in settings.items())


def _plain(value):
    """`value` with tuples as lists and NumPy scalars as Python's, as YAML's safe dumper takes them."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value.item() if hasattr(value, "item") else value


# --- run folders ----------------------------------------------------------------


# --- how long an experiment takes ---------------------------------------------------

TRAIN_RATES = {"sac-cvae": 358, "sac": 712, "ddpg": 947, "td3": 931, "ppo": 1702,
               "torchrl-mappo": 1144, "torchrl-masac": 225}
"""Env steps of training per CPU-second at the defaults on approach (2 UAVs, 1 Eve): the 2-core
development machine, one thread, 2026-12-16 (issue 14; benchmarks/README.md; TorchRL's learners:
issue 15, 8,192 env steps each, evaluations excluded).  A scenario with U UAVs runs at about 2 / U
of it (extended, 4 UAVs: 0.59 measured for SAC-CVAE, 0.65 for SAC)."""
DEFAULT_SAMPLES_PER_STEP = 0.125 * 256
"""Replay samples per env step at the off-policy defaults (updates per step x batch), at TRAIN_RATES."""
FIT_S_PER_EVE = 16.0
"""The predictor's fitting, once per scenario content (approach, 1 Eve: 16 s; extended, 3 Eves: 40 s)."""
PLANNER_S_PER_EPISODE = {"greedy": 1.0, "heuristic": 0.05, "hover": 0.02, "random": 0.02}
RATE_SHORTFALL = 2.0
"""How much longer runs take than `TRAIN_RATES` say, which come from the CPU-seconds of short runs
on one boot: the 55 runs of experiments/claims.yaml at 120,000 env steps and more (2 workers
on the 2-core machine, several boots) took 2.0x the rates' times pooled (median 1.9x, 1.5x to 2.7x
from the 10th to the 90th percentile).  Sharing the machine is not what costs: a paper-preset
SAC-CVAE run ran at 57-68 env steps/s beside another run and 59 alone (2026-12-18)."""


def estimated_seconds(plan, train):
    """CPU-seconds one planned run takes to train and evaluate, from `TRAIN_RATES`: an estimate."""
    from .learning.config import TrainConfig
    from .learning.defaults import pace
    from .sim.layout import uav_names

    episodes = train.get("eval_episodes", TrainConfig.eval_episodes)
    run, scenario = plan.run, plan.scenario
    if not run.trained:
        return PLANNER_S_PER_EPISODE[run.algo] * episodes
    rate = TRAIN_RATES[run.algo] * 2 / len(uav_names(scenario))
    if run.algo not in ("ppo", "torchrl-mappo"):  # the update's share scales with the replay samples per env step
        samples = (train.get("updates_per_step") or pace(scenario)["updates_per_step"]) * plan.algo_config.batch_size
        rate /= max(samples / DEFAULT_SAMPLES_PER_STEP, 0.25)
    evaluations = run.steps / train.get("eval_every", TrainConfig.eval_every) + 1
    return RATE_SHORTFALL * run.steps / rate + 0.02 * episodes * evaluations


def estimate_line(experiment, plans, workers):
    """One line: the CPU-hours of `plans` (the runs left) and the wall-clock on `workers` workers."""
    fits = {(p.run.scenario, p.run.weights, p.run.jamming): p.scenario.n_eves for p in plans if p.run.predictor}
    cpu_s = sum(estimated_seconds(p, experiment.train) for p in plans) + FIT_S_PER_EVE * sum(fits.values())
    return (f"estimate: about {cpu_s / 3600:,.1f} CPU-hours for the {len(plans)} runs left, so about "
            f"{cpu_s / 3600 / workers:,.1f} hours on {workers} workers (from what runs took on a 2-core "
            "machine at the defaults; a faster machine takes less)")


def is_finished(folder):
    """Whether `folder` holds a finished run (its ``run.json``)."""
    return (Path(folder) / RUN_MARKER).is_file()


def read_run_record(folder, plan=None):
    """A finished run's ``run.json``, checksum verified (`marjam.files.read_json`); with `plan`, it
    must be that run's (its recorded identity, where it records one, the plan's)."""
    from .errors import BadFile
    from .files import read_json

    path = Path(folder) / RUN_MARKER
    record = read_json(path, "run record", required=("run", "eval"))
    metrics = record["eval"].get("metrics") if isinstance(record["eval"], dict) else None
    for metric in ("total_reward", "total_secrecy_rate", "total_energy_j"):
        entry = metrics.get(metric) if isinstance(metrics, dict) else None
        if not isinstance(entry, dict) or not isinstance(entry.get("mean"), (int, float)):
            raise BadFile(f"{path}: eval.metrics.{metric}: expected the metric's mean over the evaluation episodes "
                          "(not a complete run record)")
    if plan is not None and record.get("identity") not in (None, plan.identity):
        raise BadFile(f"{path}: identity: {shown(record.get('identity'))}: the run recorded is not the run "
                      f"{plan.folder} of the experiment (identity {plan.identity}): move the folder away")
    return record


def check_output(out):
    """Refuse (`InvalidInput`) a results folder that is a file, or that cannot be created or
    written; creates nothing."""
    check_output_dir(out, "the results folder (--out)")
    return Path(out)


def prepare_output(out):
    """`check_output`, then the folder created and a file written and removed in it."""
    out = check_output(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out, prefix=".marjam-write-check-"):
            pass
    except OSError as exc:
        raise ExperimentError(f"{out}: the results folder (--out) cannot be created or written: "
                              f"{exc.strerror or exc}") from None
    return out


def run_scenario(run):
    """The scenario `run` plays: its file or shipped name, with the run's weights and jamming."""
    from .scenario import load_scenario

    return load_scenario(run.scenario).changed(run.weights, run.jamming)


def train_run(plan, folder, train):
    """Train (a learner) or take (a planner) one planned run's policy into `folder` (cleared first
    if a killed run left it half-written), evaluate it with its episodes kept; returns its
    final evaluation."""
    import torch

    from .episodes import EpisodeRecorder, save_episode
    from .evaluation import evaluate
    from .files import write_json
    from .learning.trainer import TrainConfig, Trainer
    from .policies import make_policy

    run, scenario = plan.run, plan.scenario
    folder = Path(folder)
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    config = TrainConfig(**{**train, "algo": run.algo, "steps": max(run.steps, 1), "seed": run.seed,
                            "predictor": run.predictor, "actor": run.actor, "budget_share": run.budget_share})
    torch.set_num_threads(config.threads)
    started = time.perf_counter()
    if run.algo in EXTERNAL_LEARNERS:
        from .torchrl.algorithms import train_external

        policy = train_external(run.algo, scenario, config, plan.algo_config, out=folder)
    elif run.trained:
        trainer = Trainer(scenario, config, algo_config=plan.algo_config, out=folder, progress=False)
        trainer.train()
        policy = trainer.policy()
    else:
        policy, scenario = make_policy(run.algo, scenario, seed=run.seed)
    train_s = time.perf_counter() - started
    recorder = EpisodeRecorder()
    result = evaluate(scenario, policy, config.eval_episodes, config.test_seed, progress=False, recorder=recorder)
    for episode in recorder.episodes:
        save_episode(episode, folder / "episodes")
    write_json(folder / EVAL_FILE, result)
    write_json(folder / RUN_MARKER, run_record(plan, train, round(train_s, 2), result))  # last: the run finished
    return result


def run_record(plan, train, train_s, result):
    """What ``run.json`` holds: the grid point, the folder's name, the identity and the
    configuration it hashes, the training time (s) and the final evaluation."""
    return {"run": asdict(plan.run), "name": plan.folder, "identity": plan.identity,
            "scenario": plan.scenario.to_dict(), "train": dict(train),
            "algo_config": None if plan.algo_config is None else asdict(plan.algo_config),
            "train_s": train_s, "eval": result}


# --- pools ----------------------------------------------------------------------

_PR_SET_PDEATHSIG = 1


def _watch_parent(parent_pid, interval=0.5):
    while True:
        time.sleep(interval)
        if os.getppid() != parent_pid:  # the parent died: this worker was handed to init
            os._exit(1)


def worker_init(parent_pid):
    """A pool worker's first act: die with the main process (`parent_pid`) and leave Ctrl-C to it.

    On Linux the kernel kills the worker when its parent dies (``prctl(PR_SET_PDEATHSIG,
    SIGKILL)``); everywhere a daemon thread polls the parent's pid and exits the worker once the
    parent is gone.  SIGINT (Ctrl-C in the terminal reaches the whole process group) is ignored:
    the main process decides what an interrupt stops."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the thread below still watches
    if os.getppid() != parent_pid:  # the parent died before the line above took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="marjam-parent-watch").start()


def process_pool(workers):
    """A spawn-context process pool whose workers die with this process (`worker_init`)."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=worker_init,
                               initargs=(os.getpid(),))


def _stop_process_pool(pool, kill):
    """Cancel every queued run; with `kill`, terminate the running ones at once, else wait for them."""
    if not kill:
        pool.shutdown(wait=True, cancel_futures=True)
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + 5.0
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join(1.0)


class RayPool:
    """The `submit` / `shutdown` face of a process pool, on Ray tasks.

    `address` None starts a local Ray in this process (``num_cpus`` = `workers`) and stops it
    on shutdown; otherwise it joins that cluster (``"auto"``, ``"ray://head:10001"``) and leaves
    it running.  Each run is one task of one CPU; its folder is written by the worker that runs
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
        self._tasks, self._refs = {}, []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.shutdown()

    def submit(self, fn, *args):
        """`fn(*args)` as a one-CPU Ray task; a `concurrent.futures.Future` of its result."""
        if fn not in self._tasks:
            self._tasks[fn] = self._ray.remote(num_cpus=1)(fn)
        ref = self._tasks[fn].remote(*args)
        self._refs.append(ref)
        return ref.future()

    def cancel(self, force=False):
        """Cancel every task not finished (`force`: kill the running ones' workers too)."""
        for ref in self._refs:
            try:
                self._ray.cancel(ref, force=force)
            except Exception:  # noqa: BLE001 - finished, or already cancelled
                pass

    def shutdown(self, wait=True, cancel_futures=False):
        if cancel_futures:
            self.cancel()
        if self._started:
            self._started = False
            self._ray.shutdown()


def _stop(pool, kill):
    if isinstance(pool, RayPool):
        pool.cancel(force=kill)
        pool.shutdown()
    else:
        _stop_process_pool(pool, kill)


def run_experiment(experiment, out, workers=None, progress=True, ray_address=None, use_ray=False):
    """Run every unfinished run of `experiment` into `out`, `workers` at a time (default: one per
    CPU, at most the runs left), on a local process pool, or with `use_ray` on Ray (a local one
    when `ray_address` is None); returns {run folder name: 'skipped' | 'done'} in grid order.

    `out` is checked (a folder, creatable, writable) and every finished run's ``run.json`` read
    before the first run starts.  A failed run cancels the queued runs, lets the running ones
    end, and raises; Ctrl-C (KeyboardInterrupt) cancels the queued runs and stops the running
    ones at once, then is raised again (their folders, without ``run.json``, are redone next time).
    """
    out = prepare_output(out)
    status = {}
    for plan in experiment.plans:
        if is_finished(out / plan.folder):
            read_run_record(out / plan.folder, plan)  # a corrupt or foreign record: refused, not redone
            status[plan.folder] = "skipped"
    todo = [plan for plan in experiment.plans if plan.folder not in status]
    known = set(experiment.folders)
    strays = [m.parent.name for m in sorted(out.glob(f"*/{RUN_MARKER}")) if m.parent.name not in known]
    if strays and progress:
        print(f"marjam: {len(strays)} finished run folder(s) in {out} are no run of {experiment.name} as it stands "
              f"(another configuration, or named before run folders carried their identity: `python "
              f"experiments/records.py migrate {out} {experiment.source}` renames those), e.g. {strays[0]}",
              file=sys.stderr)
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    bar = tqdm(total=len(experiment.plans), initial=len(status), unit="run", desc=experiment.name,
               disable=not progress, file=sys.stderr, dynamic_ncols=True)
    try:
        if todo:
            pool = RayPool(ray_address, workers) if use_ray else process_pool(workers)
            try:
                pending = {}
                for plan in todo:
                    pending[pool.submit(train_run, plan, out / plan.folder, experiment.train)] = plan
                while pending:
                    bar.set_postfix(running=min(workers, len(pending)), left=len(pending), refresh=True)
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for future in finished:
                        plan = pending.pop(future)
                        future.result()  # a failed run fails the experiment, its folder left without run.json
                        status[plan.folder] = "done"
                        bar.update(1)
            except BaseException as exc:
                _stop(pool, kill=isinstance(exc, KeyboardInterrupt))
                raise
            pool.shutdown(wait=True)
        bar.set_postfix(running=0, left=0, refresh=True)  # end on the final state, not the last one waited on
    finally:
        bar.close()
    return {plan.folder: status[plan.folder] for plan in experiment.plans}
