"""Files marjam writes and later reads back: written atomically, carrying a checksum of their
content, and read without ever running anything.

Three kinds, one contract (a bad file raises `BadFile` naming it and what is wrong):

- **JSON records** (``run.json``, ``eval.json``, ``config.json``, ``upper_bound.json``): a
  mapping with a ``sha256`` entry, the digest of the rest in canonical form (sorted keys).
- **Tensor files** (``checkpoint.pt``, ``replay_buffer.safetensors``): a safetensors file, which
  holds tensors and strings only, its metadata a JSON tree whose tensors are referenced by
  name, and the digest of that tree and every tensor's bytes.
- **Arrays** (the ``.npz`` episodes of `marjam.episodes`) use `array_digest` the same way.

Every write goes to a temporary file beside the target, is flushed to disk, then renamed over
it: a crash leaves the old file or the new one, never half of one.  Files written before
checksums existed (no ``sha256``) are still read, with a warning (`UncheckedFile`).
"""

import hashlib
import io
import json
import os
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np

from .errors import BadFile, InvalidInput, Notice

CHECKSUM_KEY = "sha256"
_TENSOR_REF, _ITEMS = "__tensor__", "__items__"


class UncheckedFile(Notice):
    """A file written before marjam kept checksums: read, but its content cannot be verified."""


def atomic_write(path, data):
    """Write bytes or text to `path` through a temporary file and a rename (see the module)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)  # atomic on POSIX: readers see the old file or the new one
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_figure(fig, path, **options):
    """A matplotlib figure saved to `path` with `atomic_write`, in the format its suffix names
    (PNG where it has none); `options` go to ``savefig``.  Returns `path`."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=Path(path).suffix[1:].lower() or "png", **options)
    atomic_write(path, buffer.getvalue())
    return path


def path_safe(name):
    """`name` as one path component: runs of characters other than letters, digits, '.', '_' and
    '-', and runs of dots, become one '_', with none leading (so a scenario named '../x' gives 'x',
    inside its folder)."""
    return re.sub(r"(?:[^A-Za-z0-9._-]|\.{2,})+", "_", str(name)).lstrip("._") or "_"


def _creatable(path, what):
    """Refuse (`InvalidInput`) unless the folder `path` exists or could be made, writable."""
    path = Path(path).absolute()
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        found = "a file" if existing == path else f"{existing} is a file"
        raise InvalidInput(f"{what} {path}: {found}, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InvalidInput(f"{what} {path}: {'it' if existing == path else existing} is not writable")


def check_output_dir(path, what="output folder"):
    """Before any work: `path` is a folder, or can be made one, and can be written to."""
    _creatable(path, what)


def check_output_file(path, what="output file"):
    """Before any work: `path` is not a folder, and its folder exists or can be made, writable."""
    path = Path(path)
    if path.is_dir():
        raise InvalidInput(f"{what} {path}: a folder, not a file")
    if path.exists() and not os.access(path, os.W_OK):
        raise InvalidInput(f"{what} {path}: not writable")
    _creatable(path.absolute().parent, what)


def _canonical(data):
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True).encode("utf-8")


def content_digest(data):
    """The SHA-256 (hex) of plain data in canonical form (sorted keys): an identity for its content."""
    return hashlib.sha256(_canonical(data)).hexdigest()


def array_digest(meta, arrays):
    """The SHA-256 of a JSON-able `meta` and named arrays (numpy or torch), in name order."""
    h = hashlib.sha256(_canonical(meta))
    for name in sorted(arrays):
        a = arrays[name]
        a = a.detach().cpu().contiguous().numpy() if hasattr(a, "detach") else np.ascontiguousarray(a)
        h.update(_canonical([name, str(a.dtype), list(a.shape)]))
        h.update(a.tobytes())
    return h.hexdigest()


def warn_unchecked(path):
    """Say (an `UncheckedFile` warning) that `path` is read without a checksum to verify it by."""
    warnings.warn(f"{path}: written before marjam kept checksums: read without verifying it",
                  UncheckedFile, stacklevel=3)


def checksum_mismatch(path):
    """The `BadFile` for a file whose content fails its checksum."""
    return BadFile(f"{path}: corrupt: checksum mismatch (its content changed after marjam wrote it: "
                   "restore it, or delete it and run again)")


def read_bytes(path, what):
    """The bytes of the file `path` (a `what`), refused with `BadFile` when missing, unreadable or empty."""
    path = Path(path)
    if not path.is_file():
        raise BadFile(f"{path}: no such {what}" + (" (a folder)" if path.is_dir() else ""))
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BadFile(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    if not data:
        raise BadFile(f"{path}: empty (a {what} was expected; a crash or a copy cut it short)")
    return data


# --- JSON records -------------------------------------------------------------


def write_json(path, data):
    """`data` (a mapping) with its checksum, as indented JSON, atomically."""
    body = {k: v for k, v in data.items() if k != CHECKSUM_KEY}
    body[CHECKSUM_KEY] = hashlib.sha256(_canonical(body)).hexdigest()
    atomic_write(path, json.dumps(body, indent=2, allow_nan=False) + "\n")


def read_json(path, what="JSON record", required=()):
    """A mapping `write_json` wrote, checksum verified, without its ``sha256``; `required` keys
    must be there.  Refuses a missing, empty, truncated or corrupt file with `BadFile`."""
    text = read_bytes(path, what)
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        where = f" at line {exc.lineno}, column {exc.colno}" if isinstance(exc, json.JSONDecodeError) else ""
        raise BadFile(f"{path}: not valid JSON{where} (truncated or not a {what})") from None
    if not isinstance(data, dict):
        raise BadFile(f"{path}: expected a JSON mapping (a {what}), got {type(data).__name__}")
    stored = data.pop(CHECKSUM_KEY, None)
    if stored is None:
        warn_unchecked(path)
    elif stored != hashlib.sha256(_canonical(data)).hexdigest():
        raise checksum_mismatch(path)
    missing = [k for k in required if k not in data]
    if missing:
        raise BadFile(f"{path}: missing key(s) {', '.join(missing)} (not a complete {what})")
    return data


def read_jsonl(path, what="JSON lines file", required=()):
    """The mappings of a JSON-lines file, one per line; a bad line is refused by number."""
    text = read_bytes(path, what).decode("utf-8", errors="replace")
    lines = []
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            raise BadFile(f"{path}: line {number}: not valid JSON (truncated or not a {what})") from None
        if not isinstance(entry, dict) or any(k not in entry for k in required):
            raise BadFile(f"{path}: line {number}: expected a mapping with {', '.join(required)}")
        lines.append(entry)
    return lines


# --- tensor files ---------------------------------------------------------------


def _split(value, tensors, storages):
    """`value` as JSON-able data, its tensors moved into `tensors` under generated names
    (`storages`: the memory already taken, since safetensors stores each storage once)."""
    import torch

    if isinstance(value, torch.Tensor):
        name = f"t{len(tensors)}"
        value = value.detach().cpu().contiguous()
        if value.untyped_storage().data_ptr() in storages:
            value = value.clone()  # a view of a tensor already taken: saved as its own copy
        storages.add(value.untyped_storage().data_ptr())
        tensors[name] = value
        return {_TENSOR_REF: name}
    if isinstance(value, np.ndarray):
        return _split(torch.from_numpy(np.ascontiguousarray(value)), tensors, storages)
    if isinstance(value, dict):
        if all(isinstance(k, str) for k in value):
            return {k: _split(v, tensors, storages) for k, v in value.items()}
        return {_ITEMS: [[k, _split(v, tensors, storages)] for k, v in value.items()]}  # an optimizer's int keys
    if isinstance(value, (list, tuple)):
        return [_split(v, tensors, storages) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"a tensor file holds tensors and plain data, not {type(value).__name__}")


def _join(value, tensors, path):
    if isinstance(value, dict):
        if set(value) == {_TENSOR_REF}:
            if value[_TENSOR_REF] not in tensors:
                raise BadFile(f"{path}: refers to a tensor {value[_TENSOR_REF]!r} it does not hold")
            return tensors[value[_TENSOR_REF]]
        if set(value) == {_ITEMS}:
            return {k: _join(v, tensors, path) for k, v in value[_ITEMS]}
        return {k: _join(v, tensors, path) for k, v in value.items()}
    if isinstance(value, list):
        return [_join(v, tensors, path) for v in value]
    return value


def write_tensors(path, tree):
    """A tree of dicts, lists, tensors, arrays and plain values, as a checksummed safetensors file."""
    from safetensors.torch import save

    tensors = {}
    skeleton = _split(tree, tensors, set())
    meta = json.dumps(skeleton, allow_nan=True)
    atomic_write(path, save(tensors, metadata={"tree": meta, CHECKSUM_KEY: array_digest(meta, tensors)}))


def is_tensor_file(path):
    """True when `path` starts like a safetensors file (an 8-byte header length, then '{')."""
    with open(path, "rb") as f:
        head = f.read(9)
    return len(head) == 9 and head[8:9] == b"{"


def read_tensors(path, what="tensor file", device="cpu"):
    """The tree `write_tensors` wrote, checksum verified; tensors on `device`."""
    from safetensors import SafetensorError
    from safetensors.torch import load

    data = read_bytes(path, what)
    try:
        tensors = load(data)
        header_len = int.from_bytes(data[:8], "little")
        metadata = json.loads(data[8:8 + header_len]).get("__metadata__") or {}
        tree = json.loads(metadata["tree"])
    except (SafetensorError, ValueError, KeyError, TypeError, UnicodeDecodeError) as exc:
        raise BadFile(f"{path}: not a readable {what} ({' '.join(str(exc).split()) or type(exc).__name__}; "
                      "truncated, corrupt, or another kind of file)") from None
    if metadata.get(CHECKSUM_KEY) != array_digest(metadata["tree"], tensors):
        raise checksum_mismatch(path)
    if device != "cpu":
        tensors = {k: v.to(device) for k, v in tensors.items()}
    return _join(tree, tensors, path)
