"""Named presets: whole sets of training settings a run starts from, under its own flags.

A preset sits between the defaults and what a run states: a field's value is the run's own
(a flag, an experiment file's ``train`` or ``algo_config``) where it gives one, else the
preset's, else the default.  The defaults are this project's fast trainer (SPEC 11 lets them
depart from the paper's settings where a benchmark shows they reach quality sooner:
``benchmarks/time_to_quality.py``); ``paper`` keeps the paper's protocol reproducible exactly.

``paper``: one update of batch 128 per env step (SPEC 11), over 8 copies, each algorithm's
learning rate as it was before the fast defaults, and the policy training stopped at
(``final_policy: last``): the settings every result before the fast trainer was trained with.
"""

from dataclasses import dataclass, field

from ..errors import InvalidInput


@dataclass(frozen=True)
class Preset:
    description: str
    train: dict = field(default_factory=dict)
    """`TrainConfig` fields."""
    algorithm: dict = field(default_factory=dict)
    """{algorithm name: its config's fields}."""


_PAPER_OFF_POLICY = {"batch_size": 128}

PRESETS = {
    "paper": Preset(
        "the paper's settings: one update of batch 128 per env step, 8 copies, the last policy",
        train={"envs": 8, "updates_per_step": 1.0, "final_policy": "last"},
        algorithm={"sac-cvae": {**_PAPER_OFF_POLICY, "lr": 3e-4}, "sac": {**_PAPER_OFF_POLICY, "lr": 3e-4},
                   "ddpg": {**_PAPER_OFF_POLICY, "lr": 1e-3}, "td3": {**_PAPER_OFF_POLICY, "lr": 1e-3},
                   "ppo": {}}),
}


def preset(name):
    """The `Preset` named `name` (None: none, the defaults); an unknown name is refused."""
    if name is None:
        return Preset("the defaults")
    if name not in PRESETS:
        raise InvalidInput(f"preset {name!r}: unknown; the presets are {', '.join(PRESETS)}")
    return PRESETS[name]


__all__ = ["PRESETS", "Preset", "preset"]
