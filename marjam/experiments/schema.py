"""An experiment file's schema: its keys, and each grid key's type, default, bounds and hint."""

import dataclasses
from dataclasses import dataclass
from typing import Literal

from ..errors import InvalidInput
from ..runs.methods import METHODS
from ..runs.settings import ACTOR_LAYOUTS, TrainConfig, grid_fields
from ..validation import setting


class ExperimentError(InvalidInput):
    """A bad experiment file or results folder: the message names the file, the key and the reason."""


@dataclass(frozen=True, kw_only=True)
class Grid:
    """One grid: each key a non-empty list of the values it takes (the `Run` fields they set:
    `GRID_KEYS`)."""

    scenarios: tuple[str, ...] = setting(("approach",), nonempty=True)
    algorithms: tuple[Literal[tuple(METHODS)], ...] = setting(("sac-cvae",), nonempty=True)
    jamming: tuple[bool, ...] = setting((True,), nonempty=True)
    weights: tuple[tuple[float, float] | None, ...] = setting((None,), nonempty=True, ge=0)
    budgets: tuple[int, ...] = setting((TrainConfig.steps,), nonempty=True, ge=1)
    seeds: tuple[int, ...] = setting((0,), nonempty=True, ge=0)
    predictor: tuple[bool | None, ...] = setting((None,), nonempty=True)
    actors: tuple[Literal[ACTOR_LAYOUTS], ...] = setting(("per-agent",), nonempty=True)
    gammas: tuple[float | None, ...] = setting((None,), nonempty=True, gt=0, lt=1)
    budget_share: tuple[bool | None, ...] = setting((None,), nonempty=True)


@dataclass(frozen=True, kw_only=True)
class ExperimentFile(Grid):
    """An experiment file's top level (``train``, ``algo_config`` and ``grids`` are parsed
    against `TrainConfig`, the algorithms' configs and `Grid`)."""

    name: str = setting(dataclasses.MISSING, nonempty=True)


GRID_KEYS = tuple(f.name for f in dataclasses.fields(Grid))
FILE_KEYS = ("name", "preset", "config", *GRID_KEYS, "train", "algo_config", "grids")


GRID_HINTS = {
    "scenarios": "a non-empty list of shipped scenario names or scenario files",
    "algorithms": "a non-empty list of algorithms (learners or planners)",
    "jamming": "a non-empty list of true or false",
    "weights": "a non-empty list, each null (the scenario's own weights) or [w_secrecy, w_energy], two numbers >= 0",
    "budgets": "a non-empty list of budgets in env steps, integers >= 1",
    "seeds": "a non-empty list of seeds, integers >= 0",
    "predictor": "a non-empty list of null (the algorithm's default), true or false",
    "actors": f"a non-empty list of {', '.join(ACTOR_LAYOUTS[:-1])} or {ACTOR_LAYOUTS[-1]}",
    "gammas": "a non-empty list, each null (the algorithm's discount) or a discount in (0, 1)",
    "budget_share": "a non-empty list of null (on where the budget binds), true or false",
}
GRID_TRAIN_FIELDS = grid_fields()
"""`TrainConfig` fields an experiment sets per run, with the grid key that sets them (declared
with each field, `marjam.runs.settings`)."""
