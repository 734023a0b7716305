"""Training settings as files: an experiment file's ``preset``, ``train`` and ``algo_config`` keys,
and the training config files (``marjam train --config``, an experiment's ``config:``, what
``marjam tune`` writes) made of the same keys; each read with a safe YAML load and checked whole."""

import dataclasses
from pathlib import Path

from ruamel.yaml import YAML

from ..errors import InvalidInput
from ..files import MAX_CONFIG_BYTES, atomic_write, read_text
from ..runs.methods import EXTERNAL, PLANNERS
from ..runs.settings import TrainConfig, preset
from ..validation import parse_config, shown
from .schema import GRID_KEYS, GRID_TRAIN_FIELDS, ExperimentError


def parse_train(train, source):
    """The ``train`` mapping: TrainConfig fields, validated; {field: value} of those it sets."""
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
                                  f"{', '.join(GRID_KEYS)} vary per run)")
        if key not in allowed:
            raise ExperimentError(f"{source}: train.{key}: {shown(train[key])}: not a TrainConfig field; "
                                  f"train takes {', '.join(allowed)}")
    parsed = parse_config(TrainConfig, train, source, error=ExperimentError, path="train")
    return {key: getattr(parsed, key) for key in train}


def parse_algo_config(algo_config, source):
    """The ``algo_config`` mapping: {algorithm: its config fields}, each validated against the
    algorithm's config; {algorithm: {field: value}} of those it sets."""
    from ..learning.algorithms import ALGORITHMS

    if algo_config is None:
        return {}
    if not isinstance(algo_config, dict):
        raise ExperimentError(f"{source}: algo_config: {shown(algo_config)}: expected a mapping of algorithm "
                              f"names to config fields, got {type(algo_config).__name__}")
    out = {}
    for algo, changes in algo_config.items():
        path = f"algo_config.{algo}"
        if algo not in ALGORITHMS and algo not in EXTERNAL:
            why = "a planner, which has no config" if algo in PLANNERS else "not a learning algorithm"
            raise ExperimentError(f"{source}: {path}: {shown(changes)}: {why}; algo_config takes "
                                  f"{', '.join((*ALGORITHMS, *EXTERNAL))}")
        changes = {} if changes is None else changes
        if not isinstance(changes, dict):
            raise ExperimentError(f"{source}: {path}: {shown(changes)}: expected a mapping of {algo}'s config fields")
        config_class = (external(algo, f"{source}: {path}") if algo in EXTERNAL else ALGORITHMS[algo].agent_class).config_class
        parsed = parse_config(config_class, changes, source, error=ExperimentError, path=path)
        out[algo] = {key: getattr(parsed, key) for key in changes}
    return out


def merged(under, over):
    """Two (train, algo_config) pairs as one, `over`'s value winning wherever both give one."""
    algos = {**under[1], **over[1]}
    return ({**under[0], **over[0]}, {algo: {**under[1].get(algo, {}), **over[1].get(algo, {})} for algo in algos})


def external(algo, where):
    """The `marjam.torchrl` learner named `algo`; refused (`ExperimentError`, naming `where`) when
    TorchRL is not installed."""
    try:
        from ..torchrl.algorithms import EXTERNAL_ALGORITHMS
    except ImportError as exc:
        raise ExperimentError(f"{where}: {algo}: {exc}") from None
    return EXTERNAL_ALGORITHMS[algo]


def with_preset(name, train, algo_config, source):
    """(train, algo_config) with the named preset's fields (`marjam.runs.settings`) under the
    file's own: the file's value wins where it gives one."""
    try:
        chosen = preset(name)
    except InvalidInput as exc:
        raise ExperimentError(f"{source}: preset: {exc}") from None
    return merged((chosen.train, chosen.algorithm), (train, algo_config))


def read_yaml(path, what):
    """The plain data of the YAML file at `path` (a safe load: no tags, no code), or an
    `ExperimentError` naming the file and, for a syntax error, the line."""
    from ruamel.yaml.error import MarkedYAMLError, YAMLError

    path = Path(path)
    if not path.exists():
        raise ExperimentError(f"{path}: no such {what}")
    text = read_text(path, what, MAX_CONFIG_BYTES, error=ExperimentError)  # a regular file, of a sane size
    try:
        return YAML(typ="safe").load(text)
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ExperimentError(f"{path}: {where}not valid YAML: {exc.problem or exc.context or 'syntax error'}") \
            from None
    except (YAMLError, ValueError, TypeError, RecursionError) as exc:  # ruamel's errors have many types
        raise ExperimentError(f"{path}: not valid YAML: {shown(str(exc))}") from None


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
    return with_preset(data.get("preset"), parse_train(data.get("train"), source),
                        parse_algo_config(data.get("algo_config"), source), source)


def load_training_config(path):
    """(train, algo_config) of the training config file at `path` (`training_config_from_dict`):
    what ``marjam train --config FILE`` and an experiment file's ``config: FILE`` start from, and
    what ``marjam tune`` writes."""
    return training_config_from_dict(read_yaml(path, "training config file"), source=str(path))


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

