"""Where a run's tensors live; the run's settings themselves are `marjam.runs.settings`."""

import torch

from ..errors import InvalidInput
from ..runs.settings import ACTOR_LAYOUTS, TrainConfig

__all__ = ["ACTOR_LAYOUTS", "TrainConfig", "resolve_device"]


def resolve_device(name):
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise InvalidInput("--device cuda was asked for, but torch sees no CUDA device")
    return name
