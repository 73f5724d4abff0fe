"""One sweep task, run in a worker process (local pool or Dask): simulate a variant's log, render its tiles.

The log is written by the simulate stage's loop (run_to_log), from the scene the main process loaded and
validated, so a remote worker needs no scene file; a local worker's Ctrl-C asks it to stop at a frame
boundary. Logs are written under a side name (pipeline.stages.outputs) and renamed when done, so a log under its real name is always a
finished one. Tiles go through the render stage in memory and come back as PNG bytes."""
from __future__ import annotations

import contextlib
import fcntl
import io
import tempfile
import time
from pathlib import Path

from pipeline.experiments.sweep.plan import finished_log
from pipeline.experiments.sweep.report import measure_or_fail
from pipeline.experiments.sweep.spec import shown_frame
from pipeline.experiments.workers import stop_requested, use_threads
from pipeline.stages.outputs import SideOutput

FAILED = "failed"


@contextlib.contextmanager
def claimed(log_path: Path):
    """Hold the log's claim: another sweep writing into the same folder waits here until this one's log is
    finished, then finds it and reuses it. The claim is a lock on a hidden file beside the log, kept (a lock
    file removed while another process waits on it would let a third in)."""
    lock = log_path.with_name(f".{log_path.name}.lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def simulate_variant(scene: dict, source: str, frames: int, out: Path) -> tuple[str, str, int]:
    """Write the log of a loaded scene (from `source`) to `out`; returns (status, reason, frames written).
    An interrupted run leaves nothing: its part file is removed."""
    from pipeline.stages.simulate import INTERRUPTED, run_to_log
    from schemas.log import LogWriter

    with SideOutput(out) as part:  # removed unless committed: a failed or interrupted run leaves nothing
        with open(part.path, "wb") as stream:
            result = run_to_log(scene, source, frames, LogWriter(stream), stop=stop_requested)
        if result.status == INTERRUPTED:  # the sweep says why in its table
            return result.status, "", result.frames_written
        part.commit()
    return result.status, result.reason, result.frames_written


def render_tile(log_path: Path, frame: int, args: list) -> bytes:
    """One frame under the tile's `clothsim render` options, as PNG bytes; RuntimeError with a one-line
    message on failure."""
    from PIL import Image

    from pipeline.errors import UserError
    from pipeline.stages.render import render_frames
    from pipeline.stages.render_options import parse_render_args
    from pipeline.stages.render_settings import resolve_settings
    from schemas.log import LogError, open_log
    try:
        log = open_log(log_path)
        settings = resolve_settings(parse_render_args([*args, "--frames", str(frame)]), log)
        images = list(render_frames(log, settings))  # all of the generator: it releases its GL context
    except (UserError, LogError) as exc:
        raise RuntimeError(str(exc)) from None
    buffer = io.BytesIO()
    Image.fromarray(images[0].image).save(buffer, format="PNG", compress_level=3)
    return buffer.getvalue()


def _made_meanwhile(log_path: Path, task: dict) -> bool:
    """A finished log written since this task was planned (so also with --force, an older one is not taken)."""
    try:
        newer = log_path.stat().st_mtime >= task.get("planned_at", float("inf"))
    except FileNotFoundError:
        return False
    return newer and finished_log(log_path, task["frames"])


def _finished(log_path: Path) -> tuple[str, str, int]:
    from schemas.log import open_log
    log = open_log(log_path)
    return log.run.get("status", "complete"), log.run.get("reason", ""), log.frame_count


def _simulate_or_fail(task: dict, log_path: Path) -> tuple[str, str, int]:
    try:
        return simulate_variant(task["scene"], task["source"], task["frames"], log_path)
    except Exception as exc:  # a variant that cannot run is reported, the sweep goes on (its part file is gone)
        return FAILED, f"{exc.__class__.__name__}: {exc}", 0


def run_task(task: dict) -> dict:
    """Simulate (unless the log is cached), measure and render; never raises for a variant's own failure."""
    use_threads(task.get("threads"))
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
            with contextlib.nullcontext() if returning else claimed(log_path):
                if not returning and _made_meanwhile(log_path, task):  # by another sweep sharing the folder
                    status, reason, frame_count = _finished(log_path)
                    simulated = False
                else:
                    status, reason, frame_count = _simulate_or_fail(task, log_path)
                    simulated = True
            result.update(status=status, reason=reason, simulated=simulated)
            if status in ("interrupted", FAILED):
                result["task_wall"] = time.perf_counter() - started
                return result
            if returning:
                result["log_bytes"] = log_path.read_bytes()
        if "measure_frame" in task:  # here, beside the log, rather than by the sweep reading every log back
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
