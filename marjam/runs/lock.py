"""The lock on a folder a command writes: one writer at a time.

`folder_lock` holds an exclusive, non-blocking ``fcntl.flock`` on ``.marjam.lock`` inside the
folder for as long as its ``with`` block runs: the results folder of ``marjam experiment``, its
report folder, a run folder (``marjam train``, a `Trainer` with ``out=``), a tuning folder.  A
second writer is refused at once (`InvalidInput`, exit 2): ``FOLDER is in use by pid N (since T)``.

The file holds the holder's pid and start time as text while it is held, and is emptied (never
removed, so that no two processes can each lock a file of their own) when it is released.  The
kernel drops a flock with its process, so a killed holder leaves a file with text and no lock:
the next writer takes it over and says so (a `marjam.errors.Notice`: ``marjam: warning: ...`` on
the command line's stderr).  Nothing that lists a folder counts the file: every listing looks
for run folders (``*/run.json``) or named files.

Within one process the lock is re-entrant: a command that holds its run folder's lock and then
trains into it (the trainer takes the same lock) goes on.
"""

import errno
import os
import sys
import threading
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

from ..errors import InvalidInput, Notice

LOCK_NAME = ".marjam.lock"
"""The lock file inside a locked folder."""

_held = {}
"""{the folder's resolved path: [file descriptor, depth]} of the locks this process holds."""
_guard = threading.Lock()


def _holder(text):
    """(pid, since) from a lock file's text, or None where it holds none."""
    fields = dict(line.split("=", 1) for line in text.splitlines() if "=" in line)
    return (fields.get("pid", "?"), fields.get("since", "?")) if fields else None


def _read(fd):
    os.lseek(fd, 0, os.SEEK_SET)
    return os.read(fd, 4096).decode("utf-8", errors="replace")


def _write(fd, text):
    os.lseek(fd, 0, os.SEEK_SET)
    os.ftruncate(fd, 0)
    os.write(fd, text.encode("utf-8"))
    os.fsync(fd)


def holds_lock(folder):
    """Whether this process holds `folder`'s lock."""
    return Path(folder).resolve() in _held


def acquire(folder, what):
    """Take `folder`'s lock (creating the folder), or refuse with `InvalidInput` where another
    process holds it; `what` names the folder in messages ("the run folder").  Pair with `release`."""
    import fcntl

    folder = Path(folder)
    key = folder.resolve()
    with _guard:
        if key in _held:
            _held[key][1] += 1
            return
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InvalidInput(f"{folder}: {what} cannot be locked for writing: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):  # a filesystem without locks
                warnings.warn(f"{folder}: {what} cannot be locked here ({exc.strerror or exc}): nothing stops a "
                              "second writer into it", Notice, stacklevel=3)
                _held[key] = [fd, 1]
                return
            holder = _holder(_read(fd))
            os.close(fd)
            pid, since = holder or ("?", "?")
            raise InvalidInput(f"{folder} is in use by pid {pid} (since {since}): {what} has one writer at a "
                               "time; wait for that one to end, or give another folder") from None
        left = _holder(_read(fd))
        if left is not None:
            warnings.warn(f"{folder}: took over the lock of pid {left[0]} (since {left[1]}), which ended without "
                          f"releasing it (killed?); {what} may hold its half-written files", Notice, stacklevel=3)
        since = time.strftime("%Y-%m-%d %H:%M:%S %z")
        _write(fd, f"pid={os.getpid()}\nsince={since}\ncommand={' '.join(sys.argv[:3])}\n")
        _held[key] = [fd, 1]


def release(folder):
    """Give back a lock `acquire` took (the file emptied, then unlocked)."""
    import fcntl

    key = Path(folder).resolve()
    with _guard:
        entry = _held.get(key)
        if entry is None:
            return
        entry[1] -= 1
        if entry[1] > 0:
            return
        del _held[key]
        fd = entry[0]
        try:
            _write(fd, "")
        except OSError:
            pass  # the folder was removed under us: the lock goes with the descriptor
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)


@contextmanager
def folder_lock(folder, what="the folder"):
    """Hold `folder`'s lock (`acquire`) while the ``with`` block runs; a None `folder` locks nothing."""
    if folder is None:
        yield
        return
    acquire(folder, what)
    try:
        yield
    finally:
        release(folder)


def clear_folder(folder, keep=()):
    """Remove everything in `folder` but its lock file and the entries named in `keep` (a folder
    this process has locked, cleared for a new run, or for a stopped one to continue); the folder
    itself stays."""
    import shutil

    for entry in Path(folder).iterdir():
        if entry.name == LOCK_NAME or entry.name in keep:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


__all__ = ["LOCK_NAME", "acquire", "clear_folder", "folder_lock", "holds_lock", "release"]
