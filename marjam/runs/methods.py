"""Every method marjam runs, registered once: its name (what the CLI, experiment files and run
folders spell), its kind, its label in tables and figures, where its code lives, and how it is drawn.

Kinds:

- ``learner``: trained by marjam's own trainer (`marjam.learning`), configured by its algorithm config;
- ``external``: a learner of another library, trained through `marjam.torchrl` into the same run
  folders (``pip install 'marjam[torchrl]'``); it reads the raw observations and the state (no
  LSTM predictor, joint actor or fair-share input);
- ``planner``: a policy that needs no training (`marjam.policies`), evaluated as it is beside the
  learners; the floors among them are what any method should beat.

Adding a method is one entry here and its implementation at `entry`.  The order of `METHODS` is
the order tables and legends list them (the paper's method first).
"""

from dataclasses import dataclass
from importlib import import_module
from typing import Literal

Kind = Literal["learner", "external", "planner"]


@dataclass(frozen=True)
class Method:
    name: str
    kind: Kind
    label: str
    """How tables, legends and captions name it."""
    entry: str
    """``module:attribute`` of its code: an agent class (learners), a `marjam.torchrl` algorithm
    (external) or the registry of planner policies."""
    paper: bool = False
    """Among the methods the source paper compares (Figs. 4-5)."""
    floor: bool = False
    """A floor every learned method must clear (docs/MODEL.md, "Evaluation protocol")."""
    style: tuple = ("grey", "--")
    """(colour, matplotlib line style) of a planner's reference line in the convergence figures."""
    train_rate: float | None = None
    """Env steps of training per CPU-second at the defaults on approach (2 UAVs), one thread: what
    the experiment estimate plans with (measured in benchmarks/README.md, "Design choices, measured")."""
    eval_s_per_episode: float | None = None
    """A planner's CPU-seconds per evaluation episode, for the experiment estimate."""

    @property
    def trained(self):
        return self.kind != "planner"

    def load(self):
        """The object at `entry` (imports its module: torch for the learners)."""
        module, attribute = self.entry.split(":")
        return getattr(import_module(module), attribute)


METHODS = {m.name: m for m in (
    Method("sac-cvae", "learner", "SAC-CVAE", "marjam.learning.algorithms:ALGORITHMS", paper=True, train_rate=358),
    Method("sac", "learner", "SAC", "marjam.learning.algorithms:ALGORITHMS", paper=True, train_rate=712),
    Method("ddpg", "learner", "DDPG", "marjam.learning.algorithms:ALGORITHMS", paper=True, train_rate=947),
    Method("td3", "learner", "TD3", "marjam.learning.algorithms:ALGORITHMS", paper=True, train_rate=931),
    Method("ppo", "learner", "PPO", "marjam.learning.algorithms:ALGORITHMS", paper=True, train_rate=1702),
    Method("torchrl-mappo", "external", "TorchRL MAPPO", "marjam.torchrl.algorithms:EXTERNAL_ALGORITHMS",
           train_rate=1144),
    Method("torchrl-masac", "external", "TorchRL MASAC", "marjam.torchrl.algorithms:EXTERNAL_ALGORITHMS",
           train_rate=225),
    Method("greedy", "planner", "Greedy", "marjam.policies:POLICIES", paper=True, style=("black", "--"),
           eval_s_per_episode=1.0),
    Method("heuristic", "planner", "Heuristic", "marjam.policies:POLICIES", floor=True, style=("tab:brown", "-."),
           eval_s_per_episode=0.05),
    Method("hover", "planner", "Hover", "marjam.policies:POLICIES", floor=True, style=("dimgrey", ":"),
           eval_s_per_episode=0.02),
    Method("random", "planner", "Random", "marjam.policies:POLICIES", floor=True,
           style=("darkgrey", (0, (5, 1, 1, 1, 1, 1))), eval_s_per_episode=0.02),
)}
OURS = "sac-cvae"
"""The paper's method, which the claims compare with every other."""


def names(kind=None, **flags):
    """The registered names, in registry order, of `kind` (one kind or a tuple of them; None: any)
    with every given flag (``paper=True``, ``floor=True``)."""
    kinds = (kind,) if isinstance(kind, str) else kind
    return tuple(m.name for m in METHODS.values() if (kinds is None or m.kind in kinds)
                 and all(getattr(m, flag) == value for flag, value in flags.items()))


def method(name):
    """The `Method` named `name`; an unknown name raises ValueError listing the known ones."""
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}; the methods are {', '.join(METHODS)}")
    return METHODS[name]


def label(name):
    """`name`'s label (an unregistered name is shown as it is)."""
    return METHODS[name].label if name in METHODS else name


LEARNERS = names("learner")
EXTERNAL = names("external")
PLANNERS = names("planner")
FLOORS = names(floor=True)
PAPER_METHODS = names(paper=True)

__all__ = ["EXTERNAL", "FLOORS", "LEARNERS", "METHODS", "Method", "OURS", "PAPER_METHODS", "PLANNERS", "label",
           "method", "names"]
