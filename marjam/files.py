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
it: a crash leaves the old file or the new one, never half of one.  The file gets the mode the
umask gives (``0666 & ~umask``), as every Unix tool's output does; a target that exists and is
not a regular file (a device, a FIFO, a folder) is never replaced.  Files written before
checksums existed (no ``sha256``) are still read, with a warning (`UncheckedFile`).

Every file marjam reads (these, and the scenario, experiment, config and notes files) is read
through `read_bytes`: a regular file only (a FIFO, a device or a folder is refused before it is
opened, and it is opened non-blocking, so a FIFO swapped in meanwhile cannot hang the read), of
at most the `MAX_*_BYTES` of its kind.  A file nested too deeply to parse is refused, not a
`RecursionError`.
"""

import errno
import hashlib
import io
import json
import os
import re
import secrets
import stat
import warnings
from pathlib import Path

import numpy as np

from .errors import BadFile, InvalidInput, Notice

CHECKSUM_KEY = "sha256"
_TENSOR_REF, _ITEMS = "__tensor__", "__items__"

_MiB = 2 ** 20
MAX_CONFIG_BYTES = 4 * _MiB
"""Largest scenario, experiment or training config file (YAML) read: the shipped ones take a few KiB."""
MAX_NOTES_BYTES = 4 * _MiB
"""Largest notes file `marjam report --notes` appends to the results page."""
MAX_RECORD_BYTES = 64 * _MiB
"""Largest JSON record (``run.json``, ``eval.json``, ``config.json``, ``upper_bound.json``)."""
MAX_JSONL_BYTES = 256 * _MiB
"""Largest JSON-lines file (``metrics.jsonl``: a line per periodic evaluation, a few KiB each)."""
MAX_EPISODE_BYTES = 1024 * _MiB
"""Largest episode file (``episode_<seed>.npz``); the default of `read_bytes`."""
MAX_TENSOR_BYTES = 64 * 1024 * _MiB
"""Largest tensor file (``checkpoint.pt``, ``replay_buffer.safetensors``, a cached predictor)."""


class UncheckedFile(Notice):
    """A file written before marjam kept checksums: read, but its content cannot be verified."""


def _kind_of(mode):
    """What a file of stat mode `mode` is, in words (for a refusal)."""
    for test, words in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                        (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                        (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return words
    return "not a regular file"


def _refuse_non_regular(path, what):
    """`InvalidInput` when `path` exists (links followed) and is not a regular file: an output
    never replaces a device, a FIFO or a folder (renamed over, /dev/null would become a file)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return  # missing (or a dangling link, which the rename replaces): nothing to protect
    if not stat.S_ISREG(mode):
        raise InvalidInput(f"{what} {path}: exists and is {_kind_of(mode)}, not a regular file: marjam "
                           "replaces only regular files (give a file path)")


def _temporary(path):
    """(fd, name) of a new file beside `path`, created with mode 0666 so that the umask alone
    decides its permissions (tempfile's mkstemp would make every output private, 0600)."""
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(4)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no unused temporary name", str(path.parent))


def atomic_write(path, data):
    """Write bytes or text to `path` through a temporary file and a rename (see the module);
    refuses (`InvalidInput`) a `path` that exists and is not a regular file."""
    path = Path(path)
    _refuse_non_regular(path, "output file")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _temporary(path)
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
    """Make the folder `path` (and its missing parents), write and remove a probe file in it, and
    remove the folders made: proved writable, not merely allowed by `os.access` (root is allowed
    /proc, where nothing can be made); refuses (`InvalidInput`) with the reason otherwise."""
    path = Path(path).absolute()
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        found = "a file" if existing == path else f"{existing} is a file"
        raise InvalidInput(f"{what} {path}: {found}, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InvalidInput(f"{what} {path}: {'it' if existing == path else existing} is not writable")
    made = [p for p in (path, *path.parents) if p != existing and existing in p.parents][::-1]
    try:
        for folder in made:
            folder.mkdir()
        fd, probe = _temporary(path / "probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InvalidInput(f"{what} {path}: cannot be written to ({exc.strerror or exc})") from None
    finally:  # a refusal after this check leaves nothing behind: the writers make their folders
        for folder in reversed(made):
            try:
                folder.rmdir()
            except OSError:
                pass


def check_output_dir(path, what="output folder"):
    """Before any work: `path` is a folder, or can be made one (proved, then undone), and a file
    can be written in it."""
    _creatable(path, what)


def check_output_file(path, what="output file"):
    """Before any work: `path` is not a folder nor any other non-regular file, and its folder
    exists or can be made, with a file written in it (`atomic_write` writes beside `path`); what
    writes `path` makes its folder."""
    path = Path(path)
    if path.is_dir():
        raise InvalidInput(f"{what} {path}: a folder, not a file")
    _refuse_non_regular(path, what)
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


def _size(n):
    return f"{n / _MiB:,.0f} MiB" if n >= _MiB else f"{n:,} bytes"


def read_bytes(path, what, limit=MAX_EPISODE_BYTES, *, empty=False, error=BadFile):
    """The bytes of the regular file `path` (a `what`), at most `limit` of them (a ``MAX_*_BYTES``).
    Refused with `error` (a `BadFile` by default) naming the file when it is missing, a folder, a
    FIFO, a device or a socket (checked before opening, and again on the descriptor, opened
    non-blocking so that a FIFO swapped in meanwhile cannot hang), larger than `limit`,
    unreadable, or empty (unless `empty`)."""
    path = Path(path)
    try:
        mode, size = (lambda st: (st.st_mode, st.st_size))(os.stat(path))
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(mode):
        raise error(f"{path}: no such {what} (a folder)")
    if not stat.S_ISREG(mode):
        raise error(f"{path}: {_kind_of(mode)}, not a regular file: the {what} must be one")
    too_large = f"{path}: larger than the {_size(limit)} a {what} may take: not a {what}, or damaged"
    if size > limit:
        raise error(f"{too_large} ({_size(size)})")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
        with os.fdopen(fd, "rb", buffering=0) as f:
            mode = os.fstat(fd).st_mode
            if not stat.S_ISREG(mode):  # swapped between the stat and the open
                raise error(f"{path}: {_kind_of(mode)}, not a regular file: the {what} must be one")
            data = f.read(size + 1) or b""
            while len(data) <= limit:  # the file grew after the stat
                more = f.read(min(16 * _MiB, limit + 1 - len(data)))
                if not more:
                    break
                data += more
    except OSError as exc:
        raise error(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise error(too_large)
    if not data and not empty:
        raise error(f"{path}: empty (a {what} was expected; a crash or a copy cut it short)")
    return data


def read_text(path, what, limit=MAX_CONFIG_BYTES, *, empty=True, error=BadFile):
    """The UTF-8 text of the regular file `path` (a `what`): `read_bytes`, then decoded; a file
    that is not UTF-8 is refused with `error` too."""
    data = read_bytes(path, what, limit, empty=empty, error=error)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: cannot read the {what}: not UTF-8 text (byte {exc.start})") from None


def too_deep(path, what):
    """The refusal (`BadFile`) of a file nested too deeply to parse (a `RecursionError`)."""
    return BadFile(f"{path}: nested too deeply to be read (lists or mappings inside one another thousands of "
                   f"times): not a {what} marjam wrote, or damaged")


def loads_json(text, path, what):
    """`json.loads(text)` of the file `path`, a `RecursionError` refused as `too_deep` (a
    `json.JSONDecodeError` is left to the caller, which knows what to say)."""
    try:
        return json.loads(text)
    except RecursionError:
        raise too_deep(path, what) from None


# --- JSON records -------------------------------------------------------------


def write_json(path, data):
    """`data` (a mapping) with its checksum, as indented JSON, atomically."""
    body = {k: v for k, v in data.items() if k != CHECKSUM_KEY}
    body[CHECKSUM_KEY] = hashlib.sha256(_canonical(body)).hexdigest()
    atomic_write(path, json.dumps(body, indent=2, allow_nan=False) + "\n")


def read_json(path, what="JSON record", required=()):
    """A mapping `write_json` wrote, checksum verified, without its ``sha256``; `required` keys
    must be there.  Refuses a missing, empty, truncated or corrupt file with `BadFile`."""
    text = read_bytes(path, what, MAX_RECORD_BYTES)
    try:
        data = loads_json(text, path, what)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        where = f" at line {exc.lineno}, column {exc.colno}" if isinstance(exc, json.JSONDecodeError) else ""
        raise BadFile(f"{path}: not valid JSON{where} (truncated or not a {what})") from None
    if not isinstance(data, dict):
        raise BadFile(f"{path}: expected a JSON mapping (a {what}), got {type(data).__name__}")
    stored = data.pop(CHECKSUM_KEY, None)
    if stored is None:
        warn_unchecked(path)
    else:
        try:
            digest = hashlib.sha256(_canonical(data)).hexdigest()
        except RecursionError:
            raise too_deep(path, what) from None
        if stored != digest:
            raise checksum_mismatch(path)
    missing = [k for k in required if k not in data]
    if missing:
        raise BadFile(f"{path}: missing key(s) {', '.join(missing)} (not a complete {what})")
    return data


def read_jsonl(path, what="JSON lines file", required=()):
    """The mappings of a JSON-lines file, one per line; a bad line is refused by number."""
    text = read_bytes(path, what, MAX_JSONL_BYTES).decode("utf-8", errors="replace")
    lines = []
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
        except RecursionError:
            raise BadFile(f"{path}: line {number}: nested too deeply to be read (not a {what} marjam "
                          "wrote, or damaged)") from None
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


def is_tensor_file(path, what="tensor file"):
    """True when `path` starts like a safetensors file (an 8-byte header length, then '{'); a path
    that is not a regular file is refused as `read_bytes` refuses it (a FIFO would block here)."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except OSError:
        mode = None  # missing: open() says so, as before
    if mode is not None and not stat.S_ISREG(mode):
        read_bytes(path, what)  # raises, naming what it is
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(fd, "rb", buffering=0) as f:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            read_bytes(path, what)
        head = f.read(9) or b""
    return len(head) == 9 and head[8:9] == b"{"


def read_tensors(path, what="tensor file", device="cpu"):
    """The tree `write_tensors` wrote, checksum verified; tensors on `device`."""
    from safetensors import SafetensorError
    from safetensors.torch import load

    data = read_bytes(path, what, MAX_TENSOR_BYTES)
    try:
        tensors = load(data)
        header_len = int.from_bytes(data[:8], "little")
        metadata = json.loads(data[8:8 + header_len]).get("__metadata__") or {}
        tree = json.loads(metadata["tree"])
    except RecursionError:  # parsed before the checksum is checked
        raise too_deep(path, what) from None
    except (SafetensorError, ValueError, KeyError, TypeError, UnicodeDecodeError) as exc:
        raise BadFile(f"{path}: not a readable {what} ({' '.join(str(exc).split()) or type(exc).__name__}; "
                      "truncated, corrupt, or another kind of file)") from None
    if metadata.get(CHECKSUM_KEY) != array_digest(metadata["tree"], tensors):
        raise checksum_mismatch(path)
    if device != "cpu":
        tensors = {k: v.to(device) for k, v in tensors.items()}
    try:
        return _join(tree, tensors, path)
    except RecursionError:
        raise too_deep(path, what) from None
