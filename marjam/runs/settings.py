"""A training run's settings (`TrainConfig`), each field declared once with everything that
derives from it: its bounds (checked by `marjam.validation`), its ``marjam train`` flag and help
(the field's docstring), its experiment grid key or `NOT_A_GRID_KEY`, and whether it changes what
a run learns; then the defaults that follow from the scenario and the algorithm, and the presets.

Adding a setting is one field here (plus the code that uses it): the command line
(`marjam.cli.train`), the experiment files' ``train`` mapping and grid (`marjam.runs.grid`),
training config files, tuning and the report all read it from these fields.
"""

import ast
import dataclasses
import inspect
import textwrap
from dataclasses import dataclass, field
from functools import cache
from typing import Literal

from ..errors import InvalidInput
from ..validation import CROSS_CHECKS, setting
from .methods import LEARNERS

ACTOR_LAYOUTS = ("per-agent", "joint", "shared-jammers")
"""'per-agent': each UAV's actor reads its own observation (decentralised execution); 'joint':
one actor reads the global state (the paper's); 'shared-jammers': per-agent, with one network
for all jammers, each jammer's index one of its inputs (`marjam.learning.actors`)."""
FINAL_POLICIES = ("best", "last")
WARMUPS = ("random", "heuristic")
DEVICES = ("cpu", "cuda", "auto")
NOT_A_GRID_KEY = None
"""A setting every run of an experiment shares (its ``train`` mapping), not one a grid varies."""

AlgoName = Literal[LEARNERS]
ActorLayout = Literal[ACTOR_LAYOUTS]
FinalPolicy = Literal[FINAL_POLICIES]
Warmup = Literal[WARMUPS]


def train_setting(default, *, grid, flag=None, metavar=None, choices=None, evaluation_only=False, **checks):
    """A `TrainConfig` field: `default` and `checks` as `marjam.validation.setting` takes them;
    `grid`, the experiment grid key that varies it, or `NOT_A_GRID_KEY` (said explicitly, so that
    no field is left out of the grid by omission); `flag`, its ``marjam train`` option (default
    ``--field-name``); `metavar` and `choices` for its help; `evaluation_only`, it changes how a
    run is evaluated or where it runs, not what it learns (the report does not name a run's
    method after it)."""
    return setting(default, grid=grid, flag=flag, metavar=metavar, choices=choices,
                   evaluation_only=evaluation_only, **checks)


@dataclass
class TrainConfig:
    """What a training run does; each algorithm's own hyper-parameters live in its config
    (`marjam.learning.algorithms`).  A field left None takes the default that follows from the
    scenario and the algorithm (`resolve_train_config`)."""

    algo: AlgoName = train_setting("sac-cvae", grid="algorithms")
    """The learner: sac-cvae (the paper's method), sac, ddpg, td3 or ppo."""
    steps: int = train_setting(50_000, grid="budgets", metavar="N", ge=1, le=1_000_000_000)
    """Budget in env steps, summed over all copies.

    At most 1e9: about 800 CPU-hours of SAC at its measured rate, over a thousand times the
    largest budget the experiments train, so that a typo (1e18) is refused, not started."""
    time_limit_min: float | None = train_setting(None, grid=NOT_A_GRID_KEY, metavar="MIN", gt=0)
    """Stop training once the run's wall-clock (the predictor's fitting and earlier sittings
    included) reaches this many minutes, with its closing evaluation and checkpoint as at the
    budget's end; default: none, the whole budget.  Where such a run stops depends on the
    machine, so it is not reproducible to the env step."""
    envs: int | None = train_setting(None, grid=NOT_A_GRID_KEY, metavar="B", ge=1, le=65_536)
    """Episodes simulated at once (default 32; 8 where the scenario's power budget binds, as in the
    paper preset: data is nearly free, so many copies and few updates per env step reach quality
    sooner, but not where power must be paced over the episode: benchmarks/README.md, "Time to quality")."""
    seed: int = train_setting(0, grid="seeds", metavar="S", ge=0)
    """Seeds the copies (seed + i), the networks and the replay sampling."""
    actor: ActorLayout = train_setting("per-agent", grid="actors")
    """per-agent: each UAV's actor on its own observation; joint: one actor on the global state
    (the paper's); shared-jammers: per-agent, the jammers sharing one actor network that reads
    each jammer's index too."""
    device: str = train_setting("cpu", grid=NOT_A_GRID_KEY, choices=DEVICES, evaluation_only=True)
    """Torch device; with --resume, where the run continues (a run trained on a GPU continues on a
    CPU machine, and back)."""
    threads: int = train_setting(1, grid=NOT_A_GRID_KEY, metavar="T", evaluation_only=True, ge=1, le=1024)
    """Torch CPU threads: one by default, since the networks are small and on a shared machine
    OpenMP's spinning threads slow a second process down many times."""
    eval_every: int = train_setting(2_000, grid=NOT_A_GRID_KEY, metavar="N", evaluation_only=True, ge=1)
    """Evaluate (on the validation seeds) and checkpoint every N env steps (the paper: 80), often
    enough that the best policy kept (--final-policy) is near the best met."""
    eval_episodes: int = train_setting(10, grid=NOT_A_GRID_KEY, metavar="K", evaluation_only=True, ge=1,
                                       le=100_000)
    """Episodes per evaluation, seeds eval_seed ... eval_seed + K - 1.

    At most 100,000 (`marjam.evaluation.MAX_EPISODES`): the K copies are simulated at once, and an
    evaluation the machine's memory cannot hold is refused before it allocates them."""
    eval_seed: int = train_setting(2000, grid=NOT_A_GRID_KEY, metavar="S", evaluation_only=True, ge=0)
    """First seed of the periodic evaluations: validation seeds, never the test seeds."""
    test_seed: int = train_setting(1000, grid=NOT_A_GRID_KEY, metavar="S", evaluation_only=True, ge=0)
    """First seed of the final evaluation (the test seeds 1000-1009 of docs/MODEL.md, "Evaluation
    protocol")."""
    learning_starts: int = train_setting(2_000, grid=NOT_A_GRID_KEY, metavar="N", ge=0)
    """Off-policy: env steps of warm-up actions (`warmup`: uniform random by default) before the first update."""
    warmup: Warmup = train_setting("random", grid=NOT_A_GRID_KEY)
    """Off-policy: the actions of those first env steps: random, uniform on [-1, 1]; heuristic, the
    hand-written controller's (`marjam.policies.HeuristicPolicy`), each entry perturbed by Gaussian
    noise (`marjam.learning.learners.WARMUP_NOISE`), so that the replay starts from a team that
    already coordinates (beyond the paper; benchmarks/README.md, "Learners that coordinate")."""
    updates_per_step: float | None = train_setting(None, grid=NOT_A_GRID_KEY, metavar="U", gt=0, le=1000)
    """Off-policy: gradient updates per env step (default 1/8 of a batch of 256; one, as the paper,
    where the scenario's power budget binds: benchmarks/README.md, "Time to quality")."""
    buffer_size: int | None = train_setting(None, grid=NOT_A_GRID_KEY, metavar="N", ge=1)
    """Off-policy: replay capacity in transitions.  Default: `DEFAULT_BUFFER_SIZE`, or as many as
    fit in `BUFFER_MEMORY_SHARE` of the memory available when the run starts, if fewer (the large
    scenarios': printed before the run starts, recorded in the run's config.json and run.json).
    A size given here that the machine's memory cannot hold is refused before it is allocated."""
    predictor: bool | None = train_setting(None, grid="predictor")
    """Replace each Eve's history in the inputs by the LSTM predictor's estimate (paper V-C).
    Default: on for sac-cvae, whose contribution it is; off for the baselines, as the paper compares
    them (on for a baseline is the 'SAC + LSTM' ablation)."""
    budget_share: bool | None = train_setting(None, grid="budget_share")
    """Give each UAV its fair share of its power budget (budget left per slot left, over P_max) as
    an input.  Default: on where the scenario's budget binds (N P_max > P_total), off elsewhere."""
    predictor_episodes: int = train_setting(200, grid=NOT_A_GRID_KEY, metavar="N", ge=1)
    """Episodes of the scenario's own Eve patterns the predictor first trains on."""
    predictor_epochs: int = train_setting(30, grid=NOT_A_GRID_KEY, metavar="N", ge=1)
    """Passes over those episodes' histories."""
    predictor_finetune_every: int = train_setting(10_000, grid=NOT_A_GRID_KEY, metavar="N", ge=1)
    """Fine-tune the predictor on histories collected during training every N env steps."""
    final_policy: FinalPolicy = train_setting("best", grid=NOT_A_GRID_KEY)
    """The policy the run ends with: best, the highest periodic evaluation on the validation seeds
    (kept as best.pt, as SB3's EvalCallback keeps a best model); last, where training stopped
    (checkpoint.pt, kept either way: it is what --resume continues)."""
    replay_save_mib: float = train_setting(1024.0, grid=NOT_A_GRID_KEY, metavar="MIB", evaluation_only=True,
                                           ge=0)
    """Off-policy: save the replay buffer beside each checkpoint while it takes at most MIB MiB (0:
    never): only then is a resumed run exact."""


def train_fields():
    """`TrainConfig`'s fields, in order."""
    return dataclasses.fields(TrainConfig)


def flag(field_):
    """The ``marjam train`` option of a `TrainConfig` field (or its name)."""
    field_ = field_ if isinstance(field_, dataclasses.Field) else TRAIN_FIELDS[field_]
    return field_.metadata["flag"] or "--" + field_.name.replace("_", "-")


def grid_fields():
    """{`TrainConfig` field: the experiment grid key that varies it}, for the fields a grid varies."""
    return {f.name: f.metadata["grid"] for f in train_fields() if f.metadata["grid"] is not NOT_A_GRID_KEY}


def evaluation_only_fields():
    """The `TrainConfig` fields that change how a run is evaluated or where it runs, not what it learns."""
    return frozenset(f.name for f in train_fields() if f.metadata["evaluation_only"])


@cache
def field_help(cls=TrainConfig):
    """{field: the first paragraph of its docstring, on one line}: the attribute docstrings a
    dataclass's source puts under each field (as CleanRL's and tyro's do), read with `ast`."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    helps = {}
    for statement, following in zip(body, body[1:]):
        if (isinstance(statement, ast.AnnAssign) and isinstance(following, ast.Expr)
                and isinstance(following.value, ast.Constant) and isinstance(following.value.value, str)):
            paragraph = inspect.cleandoc(following.value.value).split("\n\n")[0]
            helps[statement.target.id] = " ".join(paragraph.split())
    return helps


TRAIN_FIELDS = {f.name: f for f in dataclasses.fields(TrainConfig)}


def _warmup_problems(config):
    """A heuristic warm-up is an off-policy learner's: PPO learns from its own rollouts only."""
    if config.warmup != "random" and config.algo == "ppo":
        yield "warmup", config.warmup, "ppo learns from its own rollouts, with no warm-up: leave it random"


CROSS_CHECKS[TrainConfig] = _warmup_problems


# --- the defaults that follow from the scenario and the algorithm ------------------

PACE = {False: {"envs": 32, "updates_per_step": 0.125}, True: {"envs": 8, "updates_per_step": 1.0}}
"""{the scenario's budget binds: the copies and the updates per env step}: the defaults of
`TrainConfig.envs` and `TrainConfig.updates_per_step`.  Where the budget binds the fast pace
trained below hover, and the paper's pace (8 copies, one update per env step) above it
(docs/training.md, "Pacing a budget that binds")."""


def pace(scenario):
    """The default copies and updates per env step on `scenario` (`PACE`)."""
    return PACE[bool(scenario.budget_binds)]


DISCOUNT_WHERE_BUDGET_BINDS = {"sac-cvae": 0.97}
"""{algorithm: its default discount where the scenario's budget binds}; elsewhere, and for the
other algorithms, each algorithm's own (the paper's 0.9).  SAC-CVAE's actor follows Q's gradient,
and at 0.9 a rate penalty 60 slots ahead weighs 0.002 of one now: it spent Alice's budget early
and ended below hover, where 0.97 paced it on three training seeds (docs/training.md, "Pacing a
budget that binds").  No screen measured the baselines at 0.97, so theirs stays 0.9 [choice]."""


def discount_default(algo, scenario):
    """The discount a run of `algo` on `scenario` takes when nothing sets one
    (`DISCOUNT_WHERE_BUDGET_BINDS`), or None for the algorithm's own."""
    return DISCOUNT_WHERE_BUDGET_BINDS.get(algo) if scenario.budget_binds else None


def predictor_default(algo):
    """The LSTM predictor's default for `algo`: on for SAC-CVAE only, whose contribution it is
    (paper V-C); a baseline with it is an ablation."""
    return algo == "sac-cvae"


DEFAULT_BUFFER_SIZE = 200_000
"""Replay capacity, transitions, of a run that does not set `TrainConfig.buffer_size` and fits it."""
BUFFER_MEMORY_SHARE = 0.5
"""Largest share of the available memory a default-sized replay buffer takes: the rest is for the
networks, the simulator copies, the evaluation and the runs beside it [choice]."""


def resolve_train_config(config, scenario):
    """`config` with its scenario- and algorithm-dependent fields (None: the default) filled in."""
    changes = {key: value for key, value in pace(scenario).items() if getattr(config, key) is None}
    if config.predictor is None:
        changes["predictor"] = predictor_default(config.algo)
    if config.budget_share is None:
        changes["budget_share"] = scenario.budget_binds
    return dataclasses.replace(config, **changes)


# --- presets ----------------------------------------------------------------------


@dataclass(frozen=True)
class Preset:
    """A whole set of training settings a run starts from, under its own: a field's value is the
    run's own (a flag, an experiment file's ``train`` or ``algo_config``) where it gives one, else
    the preset's, else the default."""

    description: str
    train: dict = field(default_factory=dict)
    """`TrainConfig` fields."""
    algorithm: dict = field(default_factory=dict)
    """{algorithm name: its config's fields}."""


_PAPER_OFF_POLICY = {"batch_size": 128}
_PAPER_SAC_CVAE_UPDATE = {"alpha_lr": None, "alpha_min": 0.0, "regulariser": "sum", "lambda_without_bonus": False,
                          "q_normalised": True, "cvae_fraction": None, "zeta_value": "policy", "residual": 0.0,
                          "residual_space": "action", "q_scale": 2.5, "cvae_updates": 50_000}
"""SAC-CVAE's update as the paper prints it, which is the update of 27b71ef: one learning rate,
||a - a_zeta||^2 summed, zeta and lambda on the soft critics, K = 50,000 updates
(`marjam.SACCVAEConfig`'s legacy values and `moved_defaults`; this module stays torch-free, so a
test holds the two equal)."""

PRESETS = {
    "paper": Preset(
        "the paper's settings: one update of batch 128 per env step, 8 copies, the last policy, "
        "SAC-CVAE's update as printed, at the paper's discount 0.9",
        train={"envs": 8, "updates_per_step": 1.0, "final_policy": "last"},
        algorithm={"sac-cvae": {**_PAPER_OFF_POLICY, "lr": 3e-4, "gamma": 0.9, **_PAPER_SAC_CVAE_UPDATE},
                   "sac": {**_PAPER_OFF_POLICY, "lr": 3e-4}, "ddpg": {**_PAPER_OFF_POLICY, "lr": 1e-3},
                   "td3": {**_PAPER_OFF_POLICY, "lr": 1e-3}, "ppo": {}}),
}
"""The defaults are this project's fast trainer (docs/MODEL.md, "Algorithms", lets them depart from
the paper's settings where a benchmark shows they reach quality sooner); ``paper`` keeps the
paper's protocol reproducible exactly: one update of batch 128 per env step over 8 copies, each
algorithm's learning rate as the paper's settings had it, the policy training stopped at, and
SAC-CVAE's update as the paper prints it (whose actor adds nothing: docs/MODEL.md, "Algorithms")."""


def preset(name):
    """The `Preset` named `name` (None: none, the defaults); an unknown name is refused."""
    if name is None:
        return Preset("the defaults")
    if name not in PRESETS:
        raise InvalidInput(f"preset {name!r}: unknown; the presets are {', '.join(PRESETS)}")
    return PRESETS[name]


__all__ = ["ACTOR_LAYOUTS", "DISCOUNT_WHERE_BUDGET_BINDS", "NOT_A_GRID_KEY", "PACE", "PRESETS", "Preset", "TrainConfig", "evaluation_only_fields",
           "discount_default", "field_help", "flag", "grid_fields", "pace", "predictor_default", "preset", "resolve_train_config",
           "train_fields", "train_setting"]
