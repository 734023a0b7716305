"""Training checkpoints: tensors and plain data only, checksummed, written atomically.

``checkpoint.pt`` keeps its name (commands and documents name it), but since format 3 it is a
safetensors file (`marjam.files.write_tensors`): it cannot carry code, and a byte changed
anywhere in it fails its checksum.  A format-2 checkpoint (a ``torch.save`` archive, written
before this) is still read, with ``weights_only=True`` (no code runs) and a warning that it
cannot be verified.
"""

import warnings
import zipfile
from pathlib import Path

from ..errors import BadFile
from ..files import UncheckedFile, is_tensor_file, read_tensors, write_tensors
from ..runs.folder import BEST_NAME, CHECKPOINT_NAME, REPLAY_NAME

FORMAT = 3
"""Version of the training checkpoint's layout (3: safetensors; 2: a torch archive, still read)."""
READS = (2, 3)
REQUIRED = ("format", "train_config", "agent", "normalisers", "predictor", "scenario", "env_steps", "episodes")


def save_checkpoint(path, payload):
    """`payload` (nested dicts, lists, tensors, plain values) to `path`, atomically."""
    write_tensors(path, payload)


def checkpoint_path(path, policy=False):
    """A checkpoint file, or a run folder's latest checkpoint; with `policy`, a run folder's
    ``best.pt`` where the run ends with its best policy (`TrainConfig.final_policy`) and has one."""
    path = Path(path)
    if path.is_dir():
        path = path / (BEST_NAME if policy and (path / BEST_NAME).is_file() else CHECKPOINT_NAME)
    if not path.is_file():
        raise BadFile(f"{path}: no checkpoint there (expected a checkpoint file or a run folder "
                      f"holding {CHECKPOINT_NAME})")
    return path


def load_checkpoint(path, device="cpu"):
    """What `save_checkpoint` wrote (or a format-2 torch archive), never running code from it."""
    path = checkpoint_path(path)
    if path.stat().st_size == 0:
        raise BadFile(f"{path}: empty (a checkpoint was expected; a crash or a copy cut it short)")
    return read_tensor_tree(path, "checkpoint", device, "a format-2 checkpoint, written before marjam kept checksums")


def read_tensor_tree(path, what, device, legacy):
    """The tree of the `what` at `path`: a checksummed safetensors file (`marjam.files.read_tensors`),
    or a torch archive from before marjam kept checksums (`legacy` says which), read with
    ``weights_only=True`` so that it can run no code, and with a warning that it is unverified."""
    if is_tensor_file(path):
        return read_tensors(path, what, device)
    if not zipfile.is_zipfile(path):
        raise BadFile(f"{path}: not a marjam {what} (neither a safetensors file nor a torch archive; empty, "
                      "truncated or another kind of file)")
    import pickle

    import torch

    try:
        saved = torch.load(path, map_location=device, weights_only=True)
    except pickle.UnpicklingError as exc:
        raise BadFile(f"{path}: refused: it holds objects other than tensors and plain data, which could run "
                      f"code ({' '.join(str(exc).split()[:12])} ...)") from None
    except (RuntimeError, EOFError, zipfile.BadZipFile, KeyError, ValueError) as exc:
        raise BadFile(f"{path}: not a readable {what} ({type(exc).__name__}: "
                      f"{' '.join(str(exc).split()[:20])}; truncated or corrupt)") from None
    warnings.warn(f"{path}: {legacy}: read without verifying it", UncheckedFile, stacklevel=3)
    return saved


def load_training_checkpoint(path, device="cpu", policy=False):
    """A trainer's checkpoint (file or run folder, `checkpoint_path`), refused if its layout is not
    one this version reads."""
    path = checkpoint_path(path, policy)
    saved = load_checkpoint(path, device)
    found = saved.get("format") if isinstance(saved, dict) else None
    if found not in READS:
        raise BadFile(f"{checkpoint_path(path)}: checkpoint format {found}, this marjam reads formats "
                      f"{', '.join(map(str, READS))} (written by a different version: train again)")
    missing = [k for k in REQUIRED if k not in saved]
    if missing:
        raise BadFile(f"{checkpoint_path(path)}: missing {', '.join(missing)} (not a complete training checkpoint)")
    return saved


__all__ = ["BEST_NAME", "CHECKPOINT_NAME", "FORMAT", "READS", "REPLAY_NAME", "checkpoint_path", "load_checkpoint",
           "load_training_checkpoint", "save_checkpoint"]  # the run folder's names (`marjam.runs.folder`) too
