"""Local worker processes: how they start, and how a task asks whether Ctrl-C stopped the sweep.

Workers fork from a fork server that has imported what the tasks need (the modules the experiment names,
pipeline/experiments/preload.py for sweeps and the study), instead of spawned ones that each load it again
(about 0.45 s: numba, its compiler, the solver and the renderer). The server never makes an EGL context or
starts numba's threads, the two things that do not survive a fork. Where there is no fork server, spawned
workers import the same modules in their initialiser."""
from __future__ import annotations

import atexit
import importlib
import os
import signal
import sys
import threading
from multiprocessing import get_context

_STOP = threading.Event()


def stop_requested() -> bool:
    """True once this worker got SIGINT: a task finishes the frame in hand and stops."""
    return _STOP.is_set()


def worker_context(preload: list):
    """A multiprocessing context whose fork server has imported `preload`; started at once, so that it loads
    while the main process prepares the tasks."""
    try:
        context = get_context("forkserver")
    except ValueError:
        return get_context("spawn")
    context.set_forkserver_preload(list(preload))
    from multiprocessing import forkserver
    forkserver.ensure_running()
    return context


def init_local_worker(threads: int, preload: list) -> None:
    """Pool initialiser: `threads` cores for numba and llvmpipe; Ctrl-C asks the running task to stop. The first
    kernel call starts numba's threads, which only a worker may do."""
    os.environ.setdefault("LP_NUM_THREADS", str(threads))
    import numba
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    signal.signal(signal.SIGINT, lambda *_: _STOP.set())
    import numpy as np

    for name in preload:  # already there in a forked worker
        importlib.import_module(name)
    from sim.kernels.diagnostics import farthest_from
    farthest_from(np.zeros((1, 3)), np.zeros(3))
    atexit.register(_exit_without_teardown)


def use_threads(threads: int | None) -> None:
    """A task's own thread count (a Dask worker has no initialiser of ours)."""
    if not threads:
        return
    os.environ.setdefault("LP_NUM_THREADS", str(threads))
    try:
        import numba
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    except (ImportError, ValueError):
        pass


def _exit_without_teardown() -> None:
    """A worker's results have all been sent when it exits: skip the interpreter's teardown of numba, LLVM and
    some thousand modules (0.13 s a worker, which every sweep waits for at its end)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
