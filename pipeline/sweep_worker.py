"""One sweep task, run in a worker process (local pool or Dask): simulate a variant's log, render its tiles.

The simulation loop is simulate.py's (build_model -> Simulator -> LogWriter, from the scene the main process
loaded and validated, so a remote worker needs no scene file) without its signal handling, which only works
on a main thread, and Dask runs tasks on worker threads. A local worker's SIGINT handler sets a flag the loop
checks, so Ctrl-C ends a run at a frame boundary. Logs are written to NAME.part
and renamed when done, so a log under its real name is always a finished one.
"""
from __future__ import annotations

import atexit
import contextlib
import functools
import io
import os
import sys
import signal
import tempfile
import threading
import time
from pathlib import Path

_STOP = threading.Event()


def init_local_worker(threads: int) -> None:
    """Pool initializer: `threads` cores (one, from make_executor) for numba and llvmpipe; Ctrl-C asks the run
    to stop. A worker forked from the fork server has its libraries and numba's compiler loaded already
    (pipeline/worker_preload.py); a spawned one loads them here, before its first task, about 0.6 s. The
    first kernel call starts numba's threads, which only a worker may do: they do not survive a fork."""
    os.environ.setdefault("LP_NUM_THREADS", str(threads))
    import numba
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    signal.signal(signal.SIGINT, lambda *_: _STOP.set())
    import numpy as np

    import pipeline.worker_preload  # noqa: F401  (already there in a forked worker)
    from sim.kernels.diagnostics import farthest_from
    farthest_from(np.zeros((1, 3)), np.zeros(3))
    atexit.register(_exit_without_teardown)


def _exit_without_teardown() -> None:
    """A worker's results have all been sent when it exits: skip the interpreter's teardown of numba, LLVM and
    some thousand modules (0.13 s a worker, which every sweep waits for at its end)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def simulate(scene: dict, source: str, frames: int, out: Path) -> tuple[str, str, int]:
    """Write the log of a loaded scene (from `source`) to `out`; returns (status, reason, frames written).
    status: complete, diverged, interrupted (the part file is removed) or failed."""
    from pipeline.simulate import resolve_substeps, solver_settings, versions
    from schemas.log import LogWriter
    from sim import SimulationDiverged, Simulator, build_model

    scene_path = Path(source)
    integrator = scene["simulation"].get("integrator", "verlet")
    with contextlib.redirect_stderr(io.StringIO()):  # resolve_substeps reports its choice there
        substeps, choice = resolve_substeps(scene, scene_path, integrator, frames)
    model = build_model(scene, substeps)
    simulator = Simulator(model, integrator)
    part = out.with_name(out.name + ".part")
    out.parent.mkdir(parents=True, exist_ok=True)
    status, reason = "complete", ""
    with open(part, "wb") as stream:
        writer = LogWriter(stream)
        solver = solver_settings(model, integrator)
        if choice is not None:
            solver["substeps_auto"] = choice.reason
        writer.write_header(scene, solver, source, versions(), model.num_width_points,
                            model.num_height_points, model.triangles, model.uvs, model.pinned_indices)
        try:
            for frame in simulator.frames(frames):
                writer.write_frame(frame.index, frame.sim_time, frame.positions, frame.normals, frame.stats)
                if _STOP.is_set():
                    status = "interrupted"
                    break
        except SimulationDiverged as exc:
            status, reason = "diverged", str(exc)
        writer.close(status, reason)
    if status == "interrupted":
        part.unlink(missing_ok=True)
    else:
        os.replace(part, out)
    return status, reason, writer.frames_written


@functools.cache
def render_parser():
    """The CLI's parser for `render` (which imports only that stage); built once a worker (or once in the fork
    server), since argparse takes some 50 ms the first time."""
    from pipeline.cli import build_parser
    return build_parser(["render"])


def render_tile(log_path: Path, frame: int, args: list) -> bytes:
    """One frame through `clothsim render`; raises RuntimeError with its one-line message on failure."""
    from pipeline.errors import UserError
    with tempfile.TemporaryDirectory(prefix="clothsim-tile-") as tmp:
        argv = ["render", str(log_path), "--frames", str(frame), "--out", tmp, "--quiet", *args]
        try:
            parsed = render_parser().parse_args(argv)
            with contextlib.redirect_stdout(io.StringIO()):
                parsed.func(parsed)
        except UserError as exc:
            raise RuntimeError(str(exc)) from None
        except SystemExit:
            raise RuntimeError(f"clothsim render rejected the options {' '.join(args)}") from None
        return (Path(tmp) / f"frame_{frame:05d}.png").read_bytes()


def shown_frame(wanted: int, frame_count: int) -> int | None:
    """The chosen frame, or the last good one of a log that diverged before it."""
    if frame_count <= 0:
        return None
    return min(wanted, frame_count - 1)


def run_task(task: dict) -> dict:
    """Simulate (unless the log is cached) and render; never raises for a variant's own failure."""
    if task.get("threads"):
        os.environ.setdefault("LP_NUM_THREADS", str(task["threads"]))
        try:
            import numba
            numba.set_num_threads(max(1, min(task["threads"], numba.config.NUMBA_NUM_THREADS)))
        except (ImportError, ValueError):
            pass
    started = time.perf_counter()
    result = {"log_name": task["log_name"], "status": task.get("status", ""), "reason": "", "tiles": {},
              "render_errors": {}, "simulated": False}
    with tempfile.TemporaryDirectory(prefix="clothsim-sweep-") as tmp:
        returning = task.get("log_path") is None  # no shared store: the log travels back as bytes
        log_path = Path(tmp) / task["log_name"] if returning else Path(task["log_path"])
        if task.get("log_bytes") is not None:
            log_path.write_bytes(task["log_bytes"])
        frame_count = task.get("frame_count")
        if task["simulate"]:
            try:
                status, reason, frame_count = simulate(task["scene"], task["source"], task["frames"], log_path)
            except Exception as exc:  # a variant that cannot run is reported, the sweep goes on
                status, reason, frame_count = "failed", f"{exc.__class__.__name__}: {exc}", 0
                log_path.with_name(log_path.name + ".part").unlink(missing_ok=True)
            result.update(status=status, reason=reason, simulated=True)
            if status in ("interrupted", "failed"):
                result["task_wall"] = time.perf_counter() - started
                return result
            if returning:
                result["log_bytes"] = log_path.read_bytes()
        if "measure_frame" in task:  # here, beside the log, rather than by the sweep reading every log back
            from pipeline.sweep_report import measure_or_fail
            result["measures"] = measure_or_fail(log_path, task["measure_frame"])
        for render in task["renders"]:
            frame = shown_frame(render["frame"], frame_count)
            if frame is None:
                continue
            try:
                result["tiles"][render["tile"]] = render_tile(log_path, frame, render["args"])
            except Exception as exc:
                result["render_errors"][render["tile"]] = str(exc)
    result["task_wall"] = time.perf_counter() - started
    return result
