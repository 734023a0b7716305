"""A training run's configuration (`TrainConfig`), validated like every config (`marjam.validation`);
each algorithm's own hyper-parameters live in its config (`marjam.learning.algorithms`)."""

from dataclasses import dataclass
from typing import Literal

import torch

from ..errors import InvalidInput
from ..validation import setting
from .actors import ACTOR_LAYOUTS
from .algorithms import ALGORITHMS

AlgoName = Literal[tuple(ALGORITHMS)]
ActorLayout = Literal[tuple(ACTOR_LAYOUTS)]
FinalPolicy = Literal["best", "last"]


@dataclass
class TrainConfig:
    """What a training run does; each algorithm's own hyper-parameters live in its config
    (`SACConfig`, `DDPGConfig`, `TD3Config`, `PPOConfig`)."""

    algo: AlgoName = "sac-cvae"
    """'sac-cvae', 'sac', 'ddpg', 'td3' or 'ppo' (`marjam.learning.algorithms`)."""
    steps: int = setting(50_000, ge=1)
    """Budget in env steps, summed over all copies."""
    envs: int | None = setting(None, ge=1, le=65_536)
    """Copies stepped at once (B).  None: the scenario's pace (`marjam.learning.defaults.PACE`),
    32 where the power budget cannot bind and 8 where it binds (the paper preset: 8): data is
    nearly free, so many copies and few updates per env step reach quality sooner
    (``benchmarks/time_to_quality.py``), but not where power must be paced over the episode."""
    seed: int = setting(0, ge=0)
    """Seeds the copies (seed + i), the networks and the replay sampling."""
    actor: ActorLayout = "per-agent"
    """'per-agent' (each UAV's actor on its own observation) or 'joint' (one actor on the state)."""
    device: str = "cpu"
    """'cpu', 'cuda' or 'auto'."""
    threads: int = setting(1, ge=1, le=1024)
    """torch CPU threads.  One by default: the networks are small, and on a shared machine
    OpenMP's spinning threads turned a second process into a 30x slowdown here."""
    eval_every: int = setting(2_000, ge=1)
    """Evaluate (SPEC 12's protocol, validation seeds) and checkpoint every this many env steps
    (the paper: 80); often enough that the best policy kept (`final_policy`) is near the best met."""
    eval_episodes: int = setting(10, ge=1, le=100_000)
    """Episodes per evaluation, seeds eval_seed ... eval_seed + eval_episodes - 1."""
    eval_seed: int = setting(2000, ge=0)
    """First seed of the periodic evaluations: validation seeds, never the test seeds."""
    test_seed: int = setting(1000, ge=0)
    """First seed of the final evaluation (the test seeds 1000-1009 of the evaluation protocol)."""
    learning_starts: int = setting(2_000, ge=0)
    """Off-policy: env steps of uniform random actions before the first update."""
    updates_per_step: float | None = setting(None, gt=0, le=1000)
    """Off-policy: gradient updates per env step.  None: the scenario's pace
    (`marjam.learning.defaults.PACE`): 1/8 of a batch of 256 where the budget cannot bind (the
    paper preset: one of 128; on approach SAC-CVAE reached greedy's reward in 13,000 env steps and
    38 CPU-seconds of training, against 5,000 steps and 64 s at the paper's settings: issue 14's
    screen, README), and one, as the paper, where it binds."""
    buffer_size: int = setting(200_000, ge=1)
    """Off-policy: replay capacity in transitions."""
    predictor: bool | None = None
    """Replace each Eve's history by the LSTM's estimate (paper V-C); False keeps the full history.
    None: the algorithm's default, on for SAC-CVAE only (`marjam.learning.defaults`)."""
    budget_share: bool | None = None
    """Give each UAV its fair share of its power budget as an input (`marjam.learning.inputs`).
    None: on where the scenario's budget binds (N P_max > P_total), off elsewhere."""
    predictor_episodes: int = setting(200, ge=1)
    """Episodes of the scenario's own Eve patterns the predictor first trains on."""
    predictor_epochs: int = setting(30, ge=1)
    """Passes over those episodes' histories."""
    predictor_finetune_every: int = setting(10_000, ge=1)
    """Fine-tune the predictor on histories collected during training every this many env steps."""
    final_policy: FinalPolicy = "best"
    """The policy a run ends with (its final evaluation, `marjam eval RUN`): 'best', the one whose
    periodic evaluation on the validation seeds was highest (kept as ``best.pt``, as SB3's
    ``EvalCallback`` keeps a best model), or 'last', the one training stopped at (``checkpoint.pt``,
    kept either way: it is what ``--resume`` continues)."""
    replay_save_mib: float = setting(1024.0, ge=0)
    """Off-policy: save the replay buffer beside each checkpoint while it takes at most this many
    MiB (0: never).  Only with it is a resumed run exact (`Trainer.resume`)."""


def resolve_device(name):
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise InvalidInput("--device cuda was asked for, but torch sees no CUDA device")
    return name
