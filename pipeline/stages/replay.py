"""Stage 2: a log on rerun's timeline: an .rrd file, a spawned viewer or a running one (`replay_log`).

Frames stream from the log a batch at a time (memory stays flat whatever the log's length), after a cheap first
pass over a sample of them that finds the box the cloth sweeps, which the 3D view is framed on. A log that is only
partly readable is replayed as far as it can be read, and the command says which frames it skipped.
"""
from __future__ import annotations

import os
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.progress import progress
from pipeline.stages.rerun_blueprint import default_blueprint, view_bounds
from pipeline.stages.rerun_entities import log_static, send_frames
from schemas.log import LogContentError, LogError

DEFAULT_VIEWER_PORT = 9876
DEFAULT_VIEWER_URL = f"rerun+http://127.0.0.1:{DEFAULT_VIEWER_PORT}/proxy"
VERTICES_PER_BATCH = 1 << 17  # about 3 MB of positions and normals in hand: 52 frames of a 50x50 cloth
MAX_FRAMES_PER_BATCH = 64  # a live viewer still sees the cloth move while a long log streams in
STREAM_FLUSH_TIMEOUT_S = 10.0  # a viewer that went away must not hang the command


def _temporary_rrd(path: Path) -> Path:
    """The recording is written beside its destination and renamed at the end: a failed or interrupted replay
    never leaves a half file that make would take for up to date."""
    if path.is_dir():
        raise UserError(f"{path}: is a directory")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.open("wb").close()
    except OSError as exc:
        raise UserError(f"{path}: cannot write: {exc.strerror or exc}", code=EXIT_FAILURE) from None
    return tmp


def _spawn_viewer() -> None:
    # the venv's own `rerun`, so a viewer starts even when the venv's bin/ is not on PATH
    local = Path(sys.executable).with_name("rerun")
    rr.spawn(port=DEFAULT_VIEWER_PORT, connect=False, executable_path=str(local) if local.exists() else None)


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
    tmp = _temporary_rrd(save) if save is not None else None
    started = time.perf_counter()
    try:
        if spawn:
            _spawn_viewer()
        sinks = ([rr.FileSink(tmp)] if tmp is not None else []) + [rr.GrpcSink(url) for url in urls]
        replayed, skipped = _stream(log, chosen, sinks, quiet=quiet)
        if tmp is not None:
            os.replace(tmp, save)
            tmp = None
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    return ReplayResult(replayed, skipped, time.perf_counter() - started)


def _stream(log, chosen: range, sinks: list, quiet: bool):
    """Send the static scene, then the chosen frames a batch at a time. Returns (replayed frame numbers,
    [(skipped frame, reason)])."""
    rec = rr.RecordingStream("clothsim", recording_id=uuid.uuid4(), send_properties=False)
    rec.set_log_time_enabled(False)  # wall-clock and tick timelines would only add noise to a replay
    rec.set_log_tick_enabled(False)
    batch = max(1, min(MAX_FRAMES_PER_BATCH, VERTICES_PER_BATCH // log.topology.num_vertices))
    pinned = np.asarray(log.topology.pinned, dtype=np.intp)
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
                rec.set_sinks(*sinks, default_blueprint=default_blueprint(bounds))
                rec.send_recording_name(log.path.stem)
                log_static(rec, log, (np.asarray(bounds[0]) + bounds[1]) / 2)
            pending.append((index, frame, stats))
            if len(pending) == batch:
                _send(rec, log, pending, pinned, replayed)
        if pending:
            _send(rec, log, pending, pinned, replayed)
    if not replayed:
        raise UserError(f"{log.path}: none of the chosen frames is readable ({skipped[0][1]})")
    try:
        rec.flush(timeout_sec=STREAM_FLUSH_TIMEOUT_S)
    except RuntimeError as exc:  # raised by a gRPC sink whose viewer went away
        raise UserError(f"streaming to the viewer failed: {str(exc).splitlines()[0]}", code=EXIT_FAILURE) from None
    rec.disconnect()  # finalises the file: footer and chunk manifest
    return replayed, skipped


def _send(rec, log, pending: list, pinned, replayed: list) -> None:
    indices = [i for i, _, _ in pending]
    send_frames(rec, [f for _, f, _ in pending], [s for _, _, s in pending],
                [log.frame_times[i] for i in indices], pinned, log)
    replayed.extend(indices)
    pending.clear()
