"""Process pools whose workers die with the main process (the experiment's and the report's), and
Ray tasks behind the same face."""

import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

_PR_SET_PDEATHSIG = 1


def _watch_parent(parent_pid, interval=0.5):
    while True:
        time.sleep(interval)
        if os.getppid() != parent_pid:  # the parent died: this worker was handed to init
            os._exit(1)


def worker_init(parent_pid):
    """A pool worker's first act: die with the main process (`parent_pid`) and leave Ctrl-C to it.

    On Linux the kernel kills the worker when its parent dies (``prctl(PR_SET_PDEATHSIG,
    SIGKILL)``); everywhere a daemon thread polls the parent's pid and exits the worker once the
    parent is gone.  SIGINT (Ctrl-C in the terminal reaches the whole process group) is ignored:
    the main process decides what an interrupt stops."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the thread below still watches
    if os.getppid() != parent_pid:  # the parent died before the line above took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="marjam-parent-watch").start()


def process_pool(workers):
    """A spawn-context process pool whose workers die with this process (`worker_init`)."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=worker_init,
                               initargs=(os.getpid(),))


def _stop_process_pool(pool, kill):
    """Cancel every queued run; with `kill`, terminate the running ones at once, else wait for them."""
    if not kill:
        pool.shutdown(wait=True, cancel_futures=True)
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + 5.0
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join(1.0)


class RayPool:
    """The `submit` / `shutdown` face of a process pool, on Ray tasks.

    `address` None starts a local Ray in this process (``num_cpus`` = `workers`) and stops it
    on shutdown; otherwise it joins that cluster (``"auto"``, ``"ray://head:10001"``) and leaves
    it running.  Each run is one task of one CPU; its folder is written by the worker that runs
    it, so on a multi-node cluster the results folder must be storage every node sees.
    """

    def __init__(self, address=None, workers=None):
        try:
            import ray
        except ImportError:
            raise RuntimeError("--ray needs Ray: pip install 'marjam[ray]'") from None
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            options = {"num_cpus": workers} if address is None else {"address": address}
            ray.init(**options, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
        self._tasks, self._refs = {}, []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.shutdown()

    def submit(self, fn, *args):
        """`fn(*args)` as a one-CPU Ray task; a `concurrent.futures.Future` of its result."""
        if fn not in self._tasks:
            self._tasks[fn] = self._ray.remote(num_cpus=1)(fn)
        ref = self._tasks[fn].remote(*args)
        self._refs.append(ref)
        return ref.future()

    def cancel(self, force=False):
        """Cancel every task not finished (`force`: kill the running ones' workers too)."""
        for ref in self._refs:
            try:
                self._ray.cancel(ref, force=force)
            except Exception:  # noqa: BLE001 - finished, or already cancelled
                pass

    def shutdown(self, wait=True, cancel_futures=False):
        if cancel_futures:
            self.cancel()
        if self._started:
            self._started = False
            self._ray.shutdown()


def _stop(pool, kill):
    if isinstance(pool, RayPool):
        pool.cancel(force=kill)
        pool.shutdown()
    else:
        _stop_process_pool(pool, kill)


def stop(pool, kill):
    """Cancel every queued task of `pool`; with `kill`, stop the running ones at once."""
    _stop(pool, kill)
