"""Where a run's tensors live: its ``device`` setting (`marjam.runs.settings`) resolved against what
torch sees."""

import torch

from ..errors import InvalidInput

__all__ = ["resolve_device"]


def resolve_device(name):
    """'cpu', 'cuda' or 'auto' (CUDA where torch sees it) as a device name; CUDA asked for but absent is refused."""
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise InvalidInput("--device cuda was asked for, but torch sees no CUDA device")
    return name
