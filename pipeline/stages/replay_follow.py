"""`replay --follow`: a log that another process is still writing, on rerun's timeline frame by frame as it grows
(schemas.log.GrowingLog), until its writer finalises it. Over a shared folder or on a cluster node this is the live
view of a run whose own process has no viewer.

It follows the path it is given. `simulate` writes a new log in place, so following the target works from the
start; a run replacing an existing log (--force) writes a side name that it prints, and that is the one to follow."""
from __future__ import annotations

import contextlib
import time
from pathlib import Path

import rerun as rr

from pipeline.errors import UserError
from pipeline.progress import progress
from pipeline.stages.replay import STREAM_FLUSH_TIMEOUT_S, ReplayResult, frames_per_batch, save_output
from pipeline.stages.rerun_blueprint import live_bounds, view_bounds
from pipeline.stages.rerun_entities import log_document
from pipeline.stages.rerun_stream import begin, new_recording, send
from pipeline.stages.rerun_viewer import spawn_viewer
from schemas.log import GrowingLog, LogError

POLL_S = 0.2  # how often the file is looked at: a 50x50 run adds a chunk every few frames
DEFAULT_STALL_S = 60.0  # a log that grows no more for this long was left by a writer that died


def follow_log(path: Path, save: Path | None, urls: list, spawn: bool = False, quiet: bool = False,
               stall_s: float = DEFAULT_STALL_S, warn=print) -> tuple[ReplayResult, object]:
    """Stream the log at `path` as it grows to an .rrd (`save`, renamed over it at the end) and/or viewers at
    `urls`; returns (what was sent, the log as last read). A log that stops growing for `stall_s` seconds
    before it is finalised ends the follow with a warning, keeping what was sent."""
    if save is not None and save.resolve() == Path(path).resolve():
        raise UserError(f"--save {save}: is the log being followed")
    growing, started = GrowingLog(path), time.perf_counter()
    with save_output(save) if save is not None else contextlib.nullcontext() as out, \
            progress(desc=f"follow {Path(path).stem}", unit="frame", disable=quiet) as bar:
        rec, sent, begun = new_recording(), 0, False
        if spawn:
            spawn_viewer(rec)
        sinks = ([rr.FileSink(out.path)] if out is not None else []) + [rr.GrpcSink(url) for url in urls]
        last_growth = time.monotonic()
        while True:
            try:
                grew = growing.poll()
            except LogError as exc:
                raise UserError(str(exc)) from None
            log = growing.log
            if grew:
                last_growth = time.monotonic()
            if log is not None and log.frame_count > sent:
                try:
                    if not begun:
                        first = log.frame(0).positions
                        bounds = (view_bounds(log, range(log.frame_count)) if growing.finished else
                                  live_bounds(log, first))
                        begin(rec, sinks, log, bounds, _name(log.path))
                        begun = True
                    sent = _send_new(rec, log, sent, bar)
                except FileNotFoundError:  # renamed meanwhile (a side log put in place): found at the next poll
                    continue
                except LogError as exc:
                    raise UserError(str(exc)) from None
            if growing.finished:
                break
            if time.monotonic() - last_growth > stall_s:
                state = "its header" if log is None else f"frame {sent}"
                warn(f"clothsim replay: warning: {path}: no {state} in {stall_s:g} s and not finalised (was its "
                     f"writer killed?): stopped following after {sent} frames")
                break
            time.sleep(POLL_S)
        if sent == 0:
            raise UserError(f"{path}: no frame to replay" + ("" if growing.finished else " (the log never grew)"))
        log_document(rec, log)  # the run's state as the log ends
        try:
            rec.flush(timeout_sec=STREAM_FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            raise UserError(f"streaming to the viewer failed: {str(exc).splitlines()[0]}") from None
        rec.disconnect()
        if out is not None:
            out.commit()
    return ReplayResult(list(range(sent)), [], time.perf_counter() - started), log


def _name(path: Path) -> str:
    """The recording's name: the log's, without a side name's parts (.STEM.PID-RANDOM.part)."""
    parts = path.stem.split(".")
    return parts[1] if path.name.startswith(".") and len(parts) >= 4 and parts[-1] == "part" else path.stem


def _send_new(rec, log, sent: int, bar) -> int:
    """Send frames sent.. of the log, a batch at a time; the new count sent. A batch is read whole before it is
    sent: where the file is renamed meanwhile (a side log put in place), what was sent is counted and the rest
    goes at the next poll, each frame once."""
    batch = frames_per_batch(log)
    while sent < log.frame_count:
        indices = range(sent, min(sent + batch, log.frame_count))
        try:
            frames, stats = [log.frame(i) for i in indices], [log.stats(i) for i in indices]
        except FileNotFoundError:
            return sent
        send(rec, log, frames, stats, [log.frame_times[i] for i in indices])
        sent = indices.stop
        bar.update(len(indices))
    return sent
