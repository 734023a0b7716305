"""Finished runs read back and the statistics every table, claim and figure is made of.

`load_results` reads each finished run folder (one with ``run.json``, `marjam.experiments`) into a
`RunResult`: one value per metric, the mean over its evaluation episodes.  Every file it reads
(``run.json``, ``eval.json``, ``metrics.jsonl``, ``upper_bound.json``) is checked first: its
checksum (`marjam.files`; files written before checksums are read with an `UncheckedFile`
warning) and the shape read from it; a bad one is refused (`BadFile`, exit 2) naming the file
and the key.  Runs are identified by their recorded configuration, not their folder's name: a
folder recording the same run as another (a copy) is counted once.  Runs that differ only in
their seed form a group (`groups`), summarised by `mean_ci95`; `default_point` picks a
scenario's point of comparison.  `marjam.analysis.report`, `.claims` and `.figures` read these.
"""

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats

from ..errors import BadFile, InvalidInput
from ..experiments import RUN_MARKER, settings_text
from ..runs.grid import Run
from ..runs.methods import METHODS
from ..runs.methods import label as method_name_label
from ..runs.settings import evaluation_only_fields
from ..files import read_json, read_jsonl
from ..validation import legacy_values, parse_config

TABLE_METRICS = ("total_secrecy_rate", "total_secrecy_rate_unclipped", "min_total_secrecy_rate",
                 "min_total_secrecy_rate_unclipped", "total_energy_j", "total_reward", "rate_violations", "interference_violations")
"""The summary's columns, in order (units from `marjam.evaluation.METRICS`)."""
UPPER_BOUND_FILE = "upper_bound.json"


BOUND_SOLVER_VERSION = 2
"""The offline upper bound solver's version (`marjam.analysis.upper_bound`): part of every bound's
cache key and recorded in each run's ``upper_bound.json``; raised when the solver changes what it finds."""


def best_over_starts(bound):
    """Whether a run's upper-bound record is the current solver's, the best over warm starts (it
    records `BOUND_SOLVER_VERSION`), not an older bound warm-started from the run's own trajectory
    alone: only these are shown, and the report recomputes the others."""
    return bound is not None and bound.get("solver_version") == BOUND_SOLVER_VERSION
"""A run's cached offline upper bound (`marjam.analysis.report.bound_runs`)."""



class ReportError(InvalidInput):
    """Nothing to report: the message says what was looked for and where."""


@dataclass
class RunResult:
    """A finished run read back from its folder."""

    run: Run
    folder: Path
    eval: dict
    train_s: float
    w_secrecy: float
    """The reward weights the run trained and was evaluated with (the scenario's own when the
    grid left them null)."""
    w_energy: float
    n_eves: int
    curve: list = field(default_factory=list)
    """``metrics.jsonl``'s lines: the periodic evaluations during training (none for a planner)."""
    upper_bound: dict | None = None
    settings: dict = field(default_factory=dict)
    """What the run's experiment file changed of its training settings (`changed_settings`)."""
    named: str = ""
    """The named configuration the run's settings are, always part of its name (`NAMED`): e.g.
    " (preset paper)"; empty at the defaults."""
    variant: str = ""
    """What else tells the run's settings from another's at the same grid point (`load_results`),
    e.g. " (lr 0.000366, tau 0.00117)"; empty where no other settings ran there."""

    def value(self, metric):
        """The run's value of `metric`: its mean over the evaluation episodes."""
        return float(self.eval["metrics"][metric]["mean"])

    @property
    def method(self):
        name = method_label(self.run)
        for extra in (self.named, self.variant):  # "SAC-CVAE (no LSTM, paper preset)", not "(no LSTM) (...)"
            name = name[:-1] + ", " + extra[2:] if extra and name.endswith(")") else name + extra
        return name


def method_label(run):
    """A method's name in tables and legends: the algorithm, then what differs from its default
    (the LSTM predictor: "SAC + LSTM" for a baseline with it, "SAC-CVAE (no LSTM)" without it;
    the joint actor; a discount set; jamming off)."""
    label = method_name_label(run.algo)
    if run.predictor_ablated:
        label += " + LSTM" if run.predictor else " (no LSTM)"
    if run.gamma is not None:
        label += f" (gamma {run.gamma:g})"
    if run.budget_share is not None:
        label += f" (fair share {'on' if run.budget_share else 'off'})"
    if run.actor != "per-agent":
        label += f" ({run.actor} actor)"
    if not run.jamming:
        label += ", non-jamming"
    return label


EVALUATION_ONLY = evaluation_only_fields()
"""`TrainConfig` fields that change how a run is evaluated or where it runs, not what it learns."""


def changed_settings(run, saved, scenario):
    """{setting: value} of a trained run's ``run.json`` (`saved`) that its experiment file changed:
    its ``train`` fields that change training and differ from the defaults on `scenario` (the run's:
    a file stating a default, such as 32 copies where the budget cannot bind, changes nothing), and
    its ``algo_config`` fields that differ from the algorithm's defaults today (a grid's discount
    aside: that is `run.gamma`)."""
    from ..learning.algorithms import ALGORITHMS
    from ..learning.algorithms import algo_config_for, algorithm
    from ..runs.settings import PRESETS, TrainConfig, resolve_train_config

    known = run.algo in ALGORITHMS  # else another library's learner (TorchRL's): every field it sets counts
    train = dataclasses.asdict(resolve_train_config(TrainConfig(algo=run.algo), scenario)) if known else {}
    changed = {k: v for k, v in (saved.get("train") or {}).items()
               if k not in EVALUATION_ONLY and (k not in train or _canonical(v) != _canonical(train[k]))}
    if known:
        defaults = dataclasses.asdict(algo_config_for(run.algo, scenario=scenario))
        # a field the run's config predates meant its legacy value, which may not be today's default;
        # a record naming no config at all (marjam writes one for every trained run) tells nothing
        # from today's defaults
        saved_config = saved.get("algo_config")
        own = defaults if not saved_config else \
            {**legacy_values(algorithm(run.algo).agent_class.config_class), **saved_config}
        changed.update({k: v for k, v in own.items()
                        if k in defaults and _canonical(v) != _canonical(defaults[k])  # tuples read back as lists
                        and not (k == "gamma" and run.gamma is not None)})
        # the named configurations: each preset, then the update as it was (the fields added to
        # the algorithm since, at what they meant before), then each later commit's defaults
        # (`earlier_defaults`); a preset holding an update (the paper's) is named by the preset
        # alone, and the first match takes its fields.  The defaults that moved with the update
        # (`moved_defaults`) are what it ran: named beside it where a run differs from them
        values = {**train, **(saved.get("train") or {}), **own}
        config_class = algorithm(run.algo).agent_class.config_class
        configurations = [("preset", name, {**preset.train, **preset.algorithm.get(run.algo, {})}, {})
                          for name, preset in PRESETS.items()]
        configurations += [("update", LEGACY_UPDATE, legacy_values(config_class),
                            getattr(config_class, "moved_defaults", {}))]
        configurations += [("update", f"of {commit}", fields, {})
                           for commit, fields in getattr(config_class, "earlier_defaults", {}).items()]
        for key, name, fields, moved in configurations:
            if any(k in changed for k in fields) and all(_canonical(values.get(k)) == _canonical(v)
                                                         for k, v in fields.items()):
                rest = {k: v for k, v in changed.items() if k not in fields and k not in moved}
                rest.update({k: values[k] for k, v in moved.items() if _canonical(values.get(k)) != _canonical(v)})
                changed = {key: name, **rest}
    return changed


LEGACY_UPDATE = "of 27b71ef"
NAMED = {"update": "update {}", "preset": "{} preset"}
"""The settings a run is always named by, alone at its grid point or not: a preset's ("SAC-CVAE
(preset paper)") and, once an algorithm's defaults have moved on, the fields its config has gained
since, all at what they meant before ("SAC-CVAE (update of 27b71ef)", `marjam.validation.legacy_values`),
or the defaults of a later commit (`earlier_defaults`: "SAC-CVAE (update of eeaa927)"): their rows
are not today's defaults, and no row pools them with runs that are."""


def _name_variants(results):
    """Runs at one grid point (scenario, method, weights, budget) with different settings are
    different methods: the runs at the defaults keep the method's name, the others' names add
    what they changed, so no row ever pools two configurations.  A named configuration (`NAMED`:
    a preset, an older update) is in a run's name wherever it is; other settings only where runs
    at other settings share the grid point, for an experiment's own settings (a tiny budget's
    copies and warm-up, say) are its defaults when nothing else ran there."""
    points = {}
    for result in results:
        named = [NAMED[k].format(v) for k, v in result.settings.items() if k in NAMED]
        result.named = f" ({', '.join(named)})" if named else ""
        points.setdefault(group_key(result), {}).setdefault(_canonical(result.settings), []).append(result)
    for variants in points.values():
        if len(variants) < 2:
            continue
        for members in variants.values():
            changed = {k: v for k, v in members[0].settings.items() if k not in NAMED}
            for result in members:
                result.variant = f" ({settings_text(changed)})" if changed else ""


def mean_ci95(values):
    """(mean, half-width of the 95% t interval); the half-width is NaN for fewer than 2 values."""
    values = np.asarray(values, dtype=float)
    mean = float(values.mean())
    if len(values) < 2:
        return mean, math.nan
    half = stats.t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / math.sqrt(len(values))
    return mean, float(half)


def _bad(path, key, value, reason):
    return BadFile(f"{path}: {key}: {_shown(value)}: {reason}")


def _shown(value):
    text = repr(value) if not isinstance(value, (dict, list)) else type(value).__name__
    return text if len(text) <= 60 else text[:57] + "..."


def _number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_eval(path, prefix, evaluation):
    """An evaluation (``run.json``'s ``eval``, ``eval.json``) has the shape the report reads."""
    if not isinstance(evaluation, dict):
        raise _bad(path, prefix.rstrip(".") or "(top level)", evaluation, "expected the run's evaluation, a mapping")
    episodes = evaluation.get("episodes")
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise _bad(path, f"{prefix}episodes", episodes, "expected the number of evaluation episodes")
    metrics = evaluation.get("metrics")
    if not isinstance(metrics, dict):
        raise _bad(path, f"{prefix}metrics", metrics, "expected a mapping of metric name to its mean, std, min, max")
    for metric in TABLE_METRICS:
        entry = metrics.get(metric)
        if not isinstance(entry, dict) or not _number(entry.get("mean")):
            raise _bad(path, f"{prefix}metrics.{metric}", entry,
                       "expected a mapping with the metric's mean (a number)")


def _check_curve(path, lines):
    for number, line in enumerate(lines, 1):
        reward = line["eval"].get("total_reward") if isinstance(line["eval"], dict) else None
        if not _number(line["env_steps"]) or not isinstance(reward, dict) or not _number(reward.get("mean")):
            raise BadFile(f"{path}: line {number}: expected env_steps and eval.total_reward.mean, numbers")
    return lines


def _check_bound(path, bound):
    start = bound["start"]
    for key, value in (("total_reward", bound["total_reward"]), ("gap", bound["gap"]),
                       ("start.total_reward", start.get("total_reward") if isinstance(start, dict) else None)):
        if not _number(value):
            raise _bad(path, key, value, "expected a number")
    return bound


def _canonical(value):
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def _read_run(folder, scenarios):
    """One finished run folder read back, every file it has checked: (RunResult, what identifies
    the run it records)."""
    from ..experiments import EVAL_FILE, run_scenario
    from ..scenario import scenario_from_dict

    marker = folder / RUN_MARKER
    saved = read_json(marker, "run record", required=("run", "eval"))
    run = parse_config(Run, saved["run"], str(marker), error=BadFile, path="run")
    _check_eval(marker, "eval.", saved["eval"])
    eval_file = folder / EVAL_FILE
    if eval_file.is_file():
        evaluation = read_json(eval_file, "evaluation", required=("metrics",))
        _check_eval(eval_file, "", evaluation)
        if _canonical(evaluation) != _canonical(saved["eval"]):
            raise BadFile(f"{eval_file}: disagrees with {marker}'s eval: the folder mixes two runs' files")
    train_s = saved.get("train_s", 0.0)
    if not _number(train_s):
        raise _bad(marker, "train_s", train_s, "expected the training time in seconds, a number")
    recorded = saved.get("scenario")
    key = _canonical(recorded) if recorded is not None else (run.scenario, run.weights, run.jamming)
    if key not in scenarios:
        try:
            scenario = (scenario_from_dict(recorded, f"{marker}: scenario") if recorded is not None
                        else run_scenario(run))
        except InvalidInput as exc:
            raise BadFile(f"{marker}: scenario: the run's scenario cannot be read back: {exc}") from None
        scenarios[key] = scenario
    scenario = scenarios[key]
    curve_file = folder / "metrics.jsonl"
    curve = []  # a planner's, or a run killed before its first evaluation, has none (or an empty file)
    if curve_file.is_file() and curve_file.stat().st_size:
        curve = _check_curve(curve_file, read_jsonl(curve_file, "training curve", required=("env_steps", "eval")))
    bound_file = folder / UPPER_BOUND_FILE
    bound = (_check_bound(bound_file, read_json(bound_file, "upper bound", required=("total_reward", "gap", "start")))
             if bound_file.is_file() else None)
    identity = saved.get("identity")
    if identity is not None and not isinstance(identity, str):
        raise _bad(marker, "identity", identity, "expected the run's identity, a hex string")
    if not run.trained:  # a planner's evaluation depends on its grid point alone, not on a file's train fields
        same = ("point", _canonical(dataclasses.asdict(run)), _canonical(saved["eval"]))
    else:
        same = ("identity", identity) if identity is not None else \
            ("point", _canonical(dataclasses.asdict(run)), _canonical(saved["eval"]))
    result = RunResult(run, folder, saved["eval"], float(train_s), scenario.reward.w_secrecy,
                       scenario.reward.w_energy, scenario.n_eves, curve, bound,
                       changed_settings(run, saved, scenario) if run.trained else {})
    return result, same


def unfinished_runs(results_dirs):
    """The run folders under `results_dirs` that a run has written into but not finished (no
    ``run.json``: killed, failed or still running): the report reads none of them, and says so."""
    started = ("config.json", "metrics.jsonl", "checkpoint.pt", "eval.json")
    return [folder for results_dir in results_dirs for folder in sorted(Path(results_dir).iterdir())
            if folder.is_dir() and not (folder / RUN_MARKER).is_file()
            and any((folder / name).is_file() for name in started)]


def load_results(results_dir, copies=None):
    """Every finished run under `results_dir` (folders holding ``run.json``), sorted; several
    results folders (a list) are read as one, in the order given.

    Every file read is checked (`marjam.files`: checksum, shape): a bad one raises `BadFile`
    naming it and the key.  A run folder that records the same run as another (the same
    recorded identity; for a planner, or records older than identities, the same grid point and
    the same evaluation) is a copy and is counted once: the first folder is kept, and `copies`,
    a dict if given, receives {copy folder: kept folder}."""
    folders = [Path(d) for d in (results_dir if isinstance(results_dir, (list, tuple)) else [results_dir])]
    for folder in folders:
        if not folder.is_dir():
            raise ReportError(f"{folder}: no such results folder")
    results_dir = ", ".join(map(str, folders))
    results, scenarios, kept = [], {}, {}
    for marker in [m for folder in folders for m in sorted(folder.glob(f"*/{RUN_MARKER}"))]:
        result, same = _read_run(marker.parent, scenarios)
        if same in kept:
            if copies is not None:
                copies[result.folder] = kept[same].folder
            continue
        kept[same] = result
        results.append(result)
    results.sort(key=_order)
    _name_variants(results)
    if not results:
        raise ReportError(f"{results_dir}: no finished runs (folders with {RUN_MARKER}); "
                          "run `marjam experiment FILE --out DIR` first")
    return results


def _order(result):
    """Tables and legends list the algorithms in the registry's order (`marjam.runs.methods`, the
    paper's method first), each's variants after it."""
    r = result.run
    algo = list(METHODS).index(r.algo) if r.algo in METHODS else len(METHODS)
    return (scenario_name(r), not r.jamming, algo, r.predictor_ablated, r.actor != "per-agent", r.gamma or 0.0,
            -1 if r.budget_share is None else int(r.budget_share),
            result.w_secrecy, r.steps, r.seed)


def scenario_name(run):
    return Path(run.scenario).stem if run.scenario.endswith((".yaml", ".yml")) else run.scenario


def group_key(result):
    """What a summary row stands for: every grid axis but the seed."""
    r = result.run
    return (scenario_name(r), result.method, result.w_secrecy, result.w_energy, r.steps)


def groups(results):
    """{group key: [RunResult, one per seed]}, in the order first met."""
    out = {}
    for result in results:
        out.setdefault(group_key(result), []).append(result)
    return out


def scenarios_of(results):
    return list(dict.fromkeys(scenario_name(r.run) for r in results))


def default_weights(results, scenario):
    """The weights of the scenario's runs whose grid point left them null (the file's own);
    else the most common."""
    own = [(r.w_secrecy, r.w_energy) for r in results if scenario_name(r.run) == scenario and r.run.weights is None]
    pool = own or [(r.w_secrecy, r.w_energy) for r in results if scenario_name(r.run) == scenario]
    return max(set(pool), key=pool.count)


def default_point(results, scenario, jamming=True, predictor=None, actor="per-agent", steps=None, variants=False):
    """The scenario's runs at its default point: the scenario's own reward weights, the
    predictor asked (default None: each algorithm's own default, the LSTM for SAC-CVAE only),
    the actor layout asked (default per-agent), the default discount, and the training budget
    asked (default None: each method's own largest, so that every learner is read where its
    curve has gone furthest, as the claims' "upon convergence" asks: PPO's on-policy runs need
    many more env steps to flatten than SAC-CVAE's), planners beside them; jamming as asked.
    `variants`: also the runs whose experiment changed other settings (`_name_variants`), each
    such method at its own largest budget."""
    weights = default_weights(results, scenario)
    pick = [r for r in results if scenario_name(r.run) == scenario and (r.w_secrecy, r.w_energy) == weights
            and r.run.jamming == jamming]
    trained = [r for r in pick if r.run.trained and r.run.actor == actor and r.run.gamma is None
               and r.run.budget_share is None and (variants or not r.variant)
               and (not r.run.predictor_ablated if predictor is None else r.run.predictor == predictor)]
    largest = {}
    for r in trained:
        largest[r.method] = max(largest.get(r.method, 0), r.run.steps)
    return ([r for r in trained if r.run.steps == (largest[r.method] if steps is None else steps)]
            + [r for r in pick if not r.run.trained])


def steps_note(runs):
    """"" when the trained `runs` share one training budget (env steps); else which each method was read at
    ("PPO at 600,000 env steps; the others at 40,000"), for a figure's or claim's text."""
    budgets = {}  # {env steps: {method: None}}, the methods in the order met
    for r in runs:
        if r.run.trained:
            budgets.setdefault(r.run.steps, {})[r.method] = None
    if len(budgets) < 2:
        return ""
    common = max(budgets, key=lambda b: len(budgets[b]))
    rest = "; ".join(f"{', '.join(methods)} at {b:,} env steps"
                     for b, methods in sorted(budgets.items()) if b != common)
    return f"{rest}; the others at {common:,}"


def shared_steps(results, scenario, variants):
    """The training budget at which the most of `variants` (functions from a budget to that
    variant's runs) have runs, the largest such: a comparison of variants at one budget, never
    across budgets (None when the scenario has no trained run)."""
    budgets = sorted({r.run.steps for r in results if r.run.trained and scenario_name(r.run) == scenario},
                     reverse=True)
    return max(budgets, key=lambda budget: sum(bool(variant(budget)) for variant in variants), default=None)

