"""The grid point: what one run of an experiment is (`Run`), typed once, with its readable name
and its identity.  ``run.json`` records it (`marjam.runs.folder`), the experiment grid produces it
(`marjam.experiments`), and the report reads it back by parsing ``run.json`` into this same class."""

from dataclasses import MISSING, asdict, dataclass
from pathlib import Path

from ..files import content_digest, path_safe
from ..validation import identity_dict, setting
from .methods import PLANNERS
from .settings import predictor_default

IDENTITY_DIGITS = 8
"""Hex digits of the identity in a run folder's name."""


@dataclass(frozen=True)
class Run:
    """One point of the grid.  `steps` is 0 for a planner, which is not trained."""

    scenario: str = setting(MISSING, nonempty=True)
    algo: str = setting(MISSING, nonempty=True)
    jamming: bool = setting(MISSING)
    weights: tuple[float, float] | None = setting(MISSING, ge=0)
    steps: int = setting(MISSING, ge=0)
    seed: int = setting(MISSING, ge=0)
    predictor: bool | None = None
    """The LSTM predictor on or off; None (resolved at construction) is the algorithm's default."""
    actor: str = "per-agent"
    gamma: float | None = setting(None, gt=0, lt=1)
    """The discount, or None for the algorithm's own."""
    budget_share: bool | None = None
    """The fair-share input on or off, or None for the default (`marjam.runs.settings`)."""

    def __post_init__(self):
        if self.predictor is None:
            object.__setattr__(self, "predictor", predictor_default(self.algo) and self.trained)

    @property
    def trained(self):
        return self.algo not in PLANNERS

    @property
    def predictor_ablated(self):
        """True when the predictor differs from the algorithm's default (an ablation)."""
        return self.trained and self.predictor != predictor_default(self.algo)

    @property
    def name(self):
        """The run's readable name (path-safe): scenario, algorithm, what differs from the
        defaults, budget and seed.  Its folder adds the identity (`folder_name`)."""
        stem = Path(self.scenario).stem if self.scenario.endswith((".yaml", ".yml")) else self.scenario
        weights = "" if self.weights is None else f"-w{self.weights[0]:g}_{self.weights[1]:g}"
        lstm = ("-lstm" if self.predictor else "-nolstm") if self.predictor_ablated else ""
        gamma = "" if self.gamma is None else f"-g{self.gamma:g}"
        share = "" if self.budget_share is None else ("-share" if self.budget_share else "-noshare")
        variant = lstm + ("" if self.actor == "per-agent" else f"-{self.actor}") + gamma + share
        budget = f"-n{self.steps}" if self.trained else ""
        return path_safe(f"{path_safe(stem)}-{self.algo}{variant}{'' if self.jamming else '-nojam'}{weights}{budget}"
                         f"-seed{self.seed}")


def run_identity(run, scenario, train, algo_config):
    """The SHA-256 (hex) of a run's whole configuration: its grid point but for the scenario's
    spelling (`run.scenario`, a name or a path), the content of the scenario it plays (weights
    and jamming applied), the ``train`` fields the experiment sets and the algorithm's resolved
    config (None for a planner; a field at its ``legacy`` value left out, `identity_dict`).  A field
    the file leaves to its default is not part of it."""
    point = {k: v for k, v in asdict(run).items() if k != "scenario"}
    body = {"run": point, "scenario": scenario.to_dict(), "train": dict(sorted(train.items())),
            "algo_config": None if algo_config is None else identity_dict(algo_config)}
    return content_digest(body)


def folder_name(run, identity):
    """A run folder's name: the readable name, then the identity's first hex digits."""
    return f"{run.name}-{identity[:IDENTITY_DIGITS]}"


__all__ = ["IDENTITY_DIGITS", "Run", "folder_name", "run_identity"]
