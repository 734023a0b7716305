"""An experiment file's grid: its schema, checked whole, and its runs planned (`experiment_from_dict`).

The file format and the rules it is checked by are in `marjam.experiments`' docstring."""

import re
from dataclasses import dataclass
from itertools import product
from math import prod
from typing import Any

from ..errors import InvalidConfig, InvalidInput
from ..runs.grid import Run, folder_name, run_identity
from ..runs.methods import EXTERNAL, PLANNERS
from ..validation import parse_config, shown
from .config_files import external, load_training_config, merged, parse_algo_config, parse_train, read_yaml, with_preset
from .schema import GRID_KEYS, GRID_HINTS, FILE_KEYS, ExperimentError, ExperimentFile, Grid

_SAFE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]*")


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
        return folder_name(self.run, self.identity)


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


def _parse_grid(cls, data, source, default=None, path=""):
    """`data` parsed into `cls` (`Grid` or `ExperimentFile`), a refusal of a grid key saying
    what the key holds."""
    grid_cls = Grid
    for key in GRID_KEYS:
        if key in data:
            try:
                parse_config(grid_cls, {key: data[key]}, source, default=default, error=ExperimentError, path=path)
            except ExperimentError as exc:
                raise ExperimentError(f"{exc} ({'.'.join(filter(None, (path, key)))}: {GRID_HINTS[key]})") from None
    return parse_config(cls, data, source, default=default, error=ExperimentError, path=path)


def _check_repeats(grid, origin, source):
    for key in GRID_KEYS:
        seen = {}
        for i, value in enumerate(getattr(grid, key)):
            if value in seen:
                raise ExperimentError(f"{source}: {origin[key]}[{i}]: {shown(value)}: listed twice (also "
                                      f"{origin[key]}[{seen[value]}]): each value of a grid key gives its own runs")
            seen[value] = i

MAX_RUNS = 10_000
"""The most runs one experiment file may list (the grids' products, summed): far above the largest
shipped experiment's, below what would take minutes only to plan."""


def _check_size(parsed, source):
    """Refuse an experiment whose grids list more than `MAX_RUNS` runs, counted (the product of each
    grid's list lengths) before any is planned, or a budget over `TrainConfig.steps`' bound."""
    from ..runs.settings import TRAIN_FIELDS

    most = TRAIN_FIELDS["steps"].metadata["le"]
    for grid, origin in parsed:
        for i, budget in enumerate(grid.budgets):
            if budget > most:
                raise ExperimentError(f"{source}: {origin['budgets']}[{i}]: {shown(budget)}: a budget is at most "
                                      f"{most:,} env steps (train's --steps bound)")
    counts = [prod(len(getattr(grid, key)) for key in GRID_KEYS) for grid, _ in parsed]
    if sum(counts) > MAX_RUNS:
        each = "" if len(counts) == 1 else f" (grids of {', '.join(f'{c:,}' for c in counts)})"
        raise ExperimentError(f"{source}: the grids list {sum(counts):,} runs{each}, more than the {MAX_RUNS:,} an "
                              "experiment may hold: split it into several files, or list fewer values")

# --- planning: scenarios, configs, identities ------------------------------------


class _Planner:
    """Resolves the grid points of one experiment into `PlannedRun`s, each scenario loaded once."""

    def __init__(self, source, train, algo_config):
        self.source, self.train, self.algo_config = source, train, algo_config
        self.loaded, self.scenarios, self.configs = {}, {}, {}

    def scenario(self, spec, weights, jamming, where):
        from ..scenario import load_scenario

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

    def config(self, run, scenario):
        from ..learning.algorithms import algo_config_for

        if not run.trained:
            return None
        if run.algo in EXTERNAL:
            return self.external_config(run)
        key = (run.algo, run.gamma, scenario.budget_binds)  # where the budget binds the default discount may move
        if key not in self.configs:
            try:
                self.configs[key] = algo_config_for(run.algo, self.algo_config.get(run.algo), gamma=run.gamma,
                                                    scenario=scenario)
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
                self.configs[key] = external(run.algo, self.source).config(self.source, **fields)
            except InvalidConfig as exc:
                raise ExperimentError(f"{self.source}: algo_config.{run.algo} (gamma {run.gamma}): {exc}") from None
        return self.configs[key]

    def plan(self, run, where):
        scenario = self.scenario(run.scenario, run.weights, run.jamming, where)
        config = self.config(run, scenario)
        entry = f"{where[0]} {shown(run.scenario)}"
        return PlannedRun(run, run_identity(run, scenario, self.train, config), scenario, config, entry)


def _grid_plans(grid, origin, planner, source):
    """The planned runs of one parsed grid, in product order."""
    _check_repeats(grid, origin, source)
    plans = []
    axes = [list(enumerate(getattr(grid, key))) for key in GRID_KEYS]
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
    grid_cls, file_cls = Grid, ExperimentFile
    if not isinstance(data, dict):
        raise ExperimentError(f"{source}: expected a mapping with keys {', '.join(FILE_KEYS)} at the top level, "
                              f"got {'an empty file' if data is None else type(data).__name__}")
    for key in data:
        if key not in FILE_KEYS:
            raise ExperimentError(f"{source}: {key}: {shown(data[key])}: unknown key; known keys: "
                                  f"{', '.join(FILE_KEYS)}")
    head = _parse_grid(file_cls, {k: v for k, v in data.items() if k == "name" or k in GRID_KEYS}, source)
    if not _SAFE_NAME.fullmatch(head.name):
        raise ExperimentError(f"{source}: name: {shown(head.name)}: must be a plain folder name (letters, digits, "
                              "'.', '_' and '-', not starting with '.'): it names the results folder results/NAME")
    train, algo_config = with_preset(data.get("preset"), parse_train(data.get("train"), source),
                                      parse_algo_config(data.get("algo_config"), source), source)
    if data.get("config") is not None:
        if data.get("preset") is not None:
            raise ExperimentError(f"{source}: config: {shown(data['config'])}: a config file and a preset both "
                                  "set the runs' settings: name the preset in the config file, or drop one")
        if not isinstance(data["config"], str):
            raise ExperimentError(f"{source}: config: {shown(data['config'])}: expected the path of a training "
                                  "config file")
        train, algo_config = merged(load_training_config(data["config"]), (train, algo_config))
    top = grid_cls(**{key: getattr(head, key) for key in GRID_KEYS})
    grids = data.get("grids")
    if grids is None:
        parsed = [(top, {key: key for key in GRID_KEYS})]
    else:
        if not isinstance(grids, list) or not grids:
            raise ExperimentError(f"{source}: grids: {shown(grids)}: expected a non-empty list of grids "
                                  f"(mappings of grid keys: {', '.join(GRID_KEYS)})")
        parsed = []
        for i, grid in enumerate(grids):
            path = f"grids[{i}]"
            if grid is None:
                grid = {}
            if not isinstance(grid, dict):
                raise ExperimentError(f"{source}: {path}: {shown(grid)}: expected a mapping of grid keys "
                                      f"({', '.join(GRID_KEYS)})")
            parsed.append((_parse_grid(grid_cls, grid, source, default=top, path=path),
                           {key: f"{path}.{key}" if key in grid else key for key in GRID_KEYS}))
    _check_size(parsed, source)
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


def load_experiment(path):
    """The experiment file at `path`, checked whole (`experiment_from_dict`)."""
    return experiment_from_dict(read_yaml(path, "experiment file"), source=str(path))



__all__ = ["GRID_KEYS", "Experiment", "ExperimentFile", "Grid", "PlannedRun", "experiment_from_dict", "load_experiment"]
