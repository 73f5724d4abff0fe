"""Where the tasks of a sweep or a study run: local worker processes, or an existing Dask distributed
scheduler.

Both give the same calls (submit, completed, interrupt, close) over futures with .result(); a task is a plain
dict, its result a plain dict, and the function that runs it a module-level one, so either can carry it. The
experiment passes the function and the modules its workers preload. Local workers take one core each: the
tasks are independent, and processes scale better than a 50x50 solve's threads (2 processes ran a pinned2
sweep 1.5x faster than 1 process with 2 threads)."""
from __future__ import annotations

import os
import signal
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.experiments.workers import init_local_worker, worker_context

DASK_SCHEME = "dask://"


class LocalExecutor:
    shares_files = True

    def __init__(self, workers: int, threads: int, preload: list):
        self.workers, self.threads = workers, threads
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=worker_context(preload),
                                        initializer=init_local_worker, initargs=(threads, list(preload)))

    def submit(self, run: Callable, task: dict):
        try:
            return self.pool.submit(run, task)
        except (BrokenProcessPool, EOFError, OSError) as exc:  # the fork server or a worker died at start
            raise UserError(f"--executor local: the worker processes could not start "
                            f"({exc.__class__.__name__}: {exc})", code=EXIT_FAILURE) from None

    def completed(self, futures):
        return as_completed(futures)

    def interrupt(self, futures) -> None:
        """Drop the queued tasks and ask the running ones to stop at their next frame."""
        for future in futures:
            future.cancel()
        for pid in list(getattr(self.pool, "_processes", None) or {}):  # only this pool's own workers
            try:
                os.kill(pid, signal.SIGINT)
            except (ProcessLookupError, PermissionError):
                pass

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Each task is one Dask task on an existing cluster; the cluster is the user's and stays up."""
    threads = 1

    def __init__(self, address: str, shares_files: bool):
        try:
            from distributed import Client
        except ImportError:
            raise UserError("--executor dask://...: the dask distributed package is not installed",
                            code=EXIT_FAILURE) from None
        self.address = address
        self.shares_files = shares_files
        try:
            self.client = Client(address, timeout="5s")
        except (OSError, TimeoutError) as exc:
            raise UserError(f"--executor {address}: cannot reach the Dask scheduler: {exc}", code=EXIT_FAILURE) \
                from None

    def submit(self, run: Callable, task: dict):
        named = {"key": f"clothsim-sweep-{task['log_name']}"} if "log_name" in task else {}
        return self.client.submit(run, task, pure=False, **named)

    def completed(self, futures):
        from distributed import as_completed as dask_as_completed
        return dask_as_completed(futures)

    def interrupt(self, futures) -> None:
        self.client.cancel(list(futures))

    def close(self) -> None:
        self.client.close()


def dask_address(text: str) -> str:
    """dask://HOST:PORT -> tcp://HOST:PORT; other schemes Dask knows (tcp://, tls://) pass through."""
    if text.startswith(DASK_SCHEME):
        rest = text[len(DASK_SCHEME):]
        if not rest:
            raise UserError("--executor dask://: expected dask://HOST:PORT")
        return rest if "://" in rest else f"tcp://{rest}"
    return text


def make_executor(spec: str | None, workers: int | None, shares_store: bool, preload: list):
    """`local` (or nothing): `workers` processes, one core each (default one per core), forked from a server
    that has imported `preload`; `dask://HOST:PORT`: an existing scheduler."""
    if spec in (None, "", "local"):
        cores = os.cpu_count() or 1
        workers = cores if workers is None else workers
        if workers < 1:
            raise UserError(f"--workers: must be at least 1, got {workers}")
        return LocalExecutor(workers, threads=1, preload=preload)
    if spec.startswith(DASK_SCHEME) or spec.startswith(("tcp://", "tls://")):
        return DaskExecutor(dask_address(spec), shares_files=shares_store)
    raise UserError(f"--executor {spec}: expected local or dask://HOST:PORT")


def drive(executor, run: Callable, tasks: list, on_result: Callable) -> list:
    """Submit every task and call on_result(task, future) as each finishes. After Ctrl-C, interrupts the
    rest and returns [(task, future)] of those not handed to on_result (empty when all were); any other
    exception interrupts the rest and propagates."""
    futures = {executor.submit(run, task): task for task in tasks}
    pending = dict(futures)
    try:
        for future in executor.completed(list(futures)):
            on_result(pending[future], future)
            del pending[future]  # only now: a Ctrl-C inside on_result leaves it pending
    except KeyboardInterrupt:
        executor.interrupt(list(pending))
        return [(task, future) for future, task in pending.items()]
    except BaseException:  # on_result failed: stop the rest too
        executor.interrupt(list(pending))
        raise
    return []
