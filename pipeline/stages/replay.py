"""Stage 2: a log on rerun's timeline: an .rrd file, a spawned viewer or a running one (`replay_log`).

Frames stream from the log a batch at a time (memory stays flat whatever the log's length), after a cheap first
pass over a sample of them that finds the box the cloth sweeps, which the 3D view is framed on. A log that is only
partly readable is replayed as far as it can be read, and the command says which frames it skipped.
"""
from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from pathlib import Path

import rerun as rr

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.progress import progress
from pipeline.stages.outputs import SideOutput
from pipeline.stages.rerun_blueprint import view_bounds
from pipeline.stages.rerun_stream import begin, new_recording, send
from pipeline.stages.rerun_viewer import spawn_viewer
from schemas.log import LogContentError, LogError

VERTICES_PER_BATCH = 1 << 17  # about 3 MB of positions and normals in hand: 52 frames of a 50x50 cloth
MAX_FRAMES_PER_BATCH = 64  # a live viewer still sees the cloth move while a long log streams in
STREAM_FLUSH_TIMEOUT_S = 10.0  # a viewer that went away must not hang the command


def save_output(path: Path) -> SideOutput:
    """The recording is written under a side name beside its destination and renamed over it at the end: a
    failed or interrupted replay never leaves a half file that make would take for up to date."""
    if path.is_dir():
        raise UserError(f"{path}: is a directory")
    return SideOutput(path)


def _read(log, index: int):
    """Frame and stats of one frame, or the reason it cannot be read, in one line."""
    try:
        return log.frame(index), log.stats(index), None
    except LogContentError as exc:  # the log breaks the contract: an error, not a frame to skip
        raise UserError(str(exc)) from None
    except LogError as exc:
        return None, None, str(exc)
    except Exception as exc:  # a corrupt chunk surfaces as zstd, protobuf or numpy errors
        detail = (str(exc).splitlines() or [""])[0]
        cause = exc.__class__.__name__ + (f": {detail}" if detail else "")
        return None, None, f"{log.path}: frame {index} is unreadable ({cause})"


@dataclass
class ReplayResult:
    replayed: list  # frame numbers sent
    skipped: list  # [(frame, reason)] of those that could not be read
    wall: float  # seconds


def replay_log(log, chosen: range, save: Path | None, urls: list, spawn: bool = False,
               quiet: bool = False) -> ReplayResult:
    """Send the chosen frames of an open log to an .rrd file (written beside `save` and renamed at the end),
    to running viewers at `urls`, and/or to a viewer spawned for it."""
    if save is not None and save.resolve() == log.path.resolve():
        raise UserError(f"--save {save}: is the log being replayed")
    started = time.perf_counter()
    with save_output(save) if save is not None else contextlib.nullcontext() as out:
        rec = new_recording()
        if spawn:
            spawn_viewer(rec)
        sinks = ([rr.FileSink(out.path)] if out is not None else []) + [rr.GrpcSink(url) for url in urls]
        replayed, skipped = _stream(rec, log, chosen, sinks, quiet=quiet)
        if out is not None:
            out.commit()
    return ReplayResult(replayed, skipped, time.perf_counter() - started)


def _stream(rec, log, chosen: range, sinks: list, quiet: bool):
    """Send the static scene, then the chosen frames a batch at a time. Returns (replayed frame numbers,
    [(skipped frame, reason)])."""
    batch = frames_per_batch(log)
    replayed, skipped, pending = [], [], []
    with progress(total=len(chosen), desc=log.path.stem, unit="frame", disable=quiet) as bar:
        for index in chosen:
            frame, stats, reason = _read(log, index)
            bar.update(1)
            if reason:
                skipped.append((index, reason))
                continue
            if not replayed and not pending:  # the first readable frame: the layout and the static scene
                bounds = view_bounds(log, chosen) or (frame.positions.min(axis=0), frame.positions.max(axis=0))
                begin(rec, sinks, log, bounds, log.path.stem)
            pending.append((index, frame, stats))
            if len(pending) == batch:
                _send(rec, log, pending, replayed)
        if pending:
            _send(rec, log, pending, replayed)
    if not replayed:
        raise UserError(f"{log.path}: none of the chosen frames is readable ({skipped[0][1]})")
    try:
        rec.flush(timeout_sec=STREAM_FLUSH_TIMEOUT_S)
    except RuntimeError as exc:  # raised by a gRPC sink whose viewer went away
        raise UserError(f"streaming to the viewer failed: {str(exc).splitlines()[0]}", code=EXIT_FAILURE) from None
    rec.disconnect()  # finalises the file: footer and chunk manifest
    return replayed, skipped


def frames_per_batch(log) -> int:
    return max(1, min(MAX_FRAMES_PER_BATCH, VERTICES_PER_BATCH // log.topology.num_vertices))


def _send(rec, log, pending: list, replayed: list) -> None:
    indices = [i for i, _, _ in pending]
    send(rec, log, [f for _, f, _ in pending], [s for _, _, s in pending], [log.frame_times[i] for i in indices])
    replayed.extend(indices)
    pending.clear()
