"""Checkpoints written atomically: a crash mid-write never leaves a corrupt file as the latest."""

import os
import tempfile
from pathlib import Path

import torch

CHECKPOINT_NAME = "checkpoint.pt"
FORMAT = 2
"""Version of the training checkpoint's layout (2: any algorithm, its state under 'agent')."""


def save_checkpoint(path, payload):
    """torch.save to a temporary file beside `path`, flushed to disk, then renamed over it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)  # atomic on POSIX: readers see the old file or the new one
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def checkpoint_path(path):
    """A checkpoint file, or the latest checkpoint of a run folder."""
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT_NAME
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no checkpoint there (expected a checkpoint file or a run folder "
                                f"holding {CHECKPOINT_NAME})")
    return path


def load_checkpoint(path, device="cpu"):
    return torch.load(checkpoint_path(path), map_location=device, weights_only=False)


def load_training_checkpoint(path, device="cpu"):
    """A trainer's checkpoint (file or run folder), refused if its layout is not this version's."""
    saved = load_checkpoint(path, device)
    if not isinstance(saved, dict) or saved.get("format") != FORMAT:
        found = saved.get("format") if isinstance(saved, dict) else None
        raise ValueError(f"{checkpoint_path(path)}: checkpoint format {found}, this marjam reads format {FORMAT} "
                         "(written by a different version: train again)")
    return saved
