"""Stage 2: `clothsim replay` puts a log on rerun's timeline: an .rrd file, a spawned viewer or a running one.

Frames stream from the log a batch at a time (memory stays flat whatever the log's length). A log that is only
partly readable is replayed as far as it can be read, and the command says which frames it skipped.
"""
from __future__ import annotations

import os
import re
import socket
import sys
import time
import uuid
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import rerun as rr

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.logs import open_log_for
from pipeline.progress import progress
from pipeline.replay_blueprint import default_blueprint
from pipeline.replay_entities import log_static, send_frames
from schemas.log import LogError

DEFAULT_VIEWER_PORT = 9876
DEFAULT_VIEWER_URL = f"rerun+http://127.0.0.1:{DEFAULT_VIEWER_PORT}/proxy"
VERTICES_PER_BATCH = 1 << 17  # about 3 MB of positions and normals in hand: 52 frames of a 50x50 cloth
MAX_FRAMES_PER_BATCH = 64  # a live viewer still sees the cloth move while a long log streams in
STREAM_FLUSH_TIMEOUT_S = 10.0  # a viewer that went away must not hang the command


def register(sub, help_line: str) -> None:
    p = sub.add_parser("replay", help=help_line,
                       description="Replay an MCAP log into rerun: the cloth mesh, pinned masses, colliders and "
                                   "solver plots on two timelines, frame and sim_time, with a default layout. "
                                   "Without --save, --spawn or --connect it writes LOG.rrd next to the log.")
    p.add_argument("log", type=Path, metavar="LOG.mcap", help="a log written by clothsim simulate")
    p.add_argument("--save", type=Path, metavar="PATH.rrd",
                   help="write the recording here (overwritten; default LOG.rrd beside the log when no viewer "
                        "is named)")
    p.add_argument("--spawn", action="store_true", help="start a rerun viewer and stream to it")
    p.add_argument("--connect", nargs="?", const=DEFAULT_VIEWER_URL, metavar="ADDR",
                   help=f"stream to a running viewer: a rerun+http:// URL, HOST:PORT or PORT "
                        f"(default {DEFAULT_VIEWER_URL}; bare --connect goes after LOG.mcap)")
    p.add_argument("--frames", metavar="A:B",
                   help="replay frames A..B-1 (Python slice: either end may be left out, negatives count from "
                        "the end, A:B:STEP takes every STEP-th; a single N is frame N alone)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def select_frames(spec: str | None, frame_count: int, path: Path) -> range:
    everything = range(frame_count)
    if spec is None:
        return everything
    match = re.fullmatch(r"\s*(-?\d+)?\s*(?::\s*(-?\d+)?\s*(?::\s*(\d+)?\s*)?)?", spec)
    if not match or not spec.strip():
        raise UserError(f"--frames {spec!r}: expected A:B, A:B:STEP or N (frame numbers)")
    start, stop, step = (None if g is None else int(g) for g in match.groups())
    if ":" not in spec:  # a single frame
        stop = None if start == -1 else start + 1
    if step == 0:
        raise UserError(f"--frames {spec!r}: STEP must be at least 1")
    chosen = everything[slice(start, stop, step)]
    if not chosen:
        raise UserError(f"--frames {spec!r}: selects no frame of {path}, which has {frame_count} "
                        f"(0..{frame_count - 1})")
    return chosen


def viewer_url(address: str) -> str:
    """Accept what a user would type: a full rerun URL, HOST:PORT or a bare PORT."""
    if re.match(r"^rerun(\+https?)?://", address):
        return address
    if re.fullmatch(r"\d+", address):
        return f"rerun+http://127.0.0.1:{address}/proxy"
    if re.fullmatch(r"[\w.\-]+:\d+|\[[0-9a-fA-F:]+\]:\d+", address):
        return f"rerun+http://{address}/proxy"
    raise UserError(f"--connect {address!r}: expected rerun+http://HOST:PORT/proxy, HOST:PORT or PORT")


def check_viewer_listening(url: str) -> None:
    """Fail at once, not after rerun's own connect retries, when nothing listens at the viewer's address."""
    address = urlsplit(url.replace("rerun://", "rerun+http://", 1))
    if address.port is None:
        return
    try:
        socket.create_connection((address.hostname, address.port), timeout=3).close()
    except OSError as exc:
        raise UserError(f"--connect {url}: no rerun viewer is listening there ({exc.strerror or exc}); start one "
                        f"with `rerun` or use --spawn", code=EXIT_FAILURE) from None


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
    except LogError as exc:
        return None, None, str(exc)
    except Exception as exc:  # a corrupt chunk surfaces as zstd, protobuf or numpy errors
        detail = (str(exc).splitlines() or [""])[0]
        cause = exc.__class__.__name__ + (f": {detail}" if detail else "")
        return None, None, f"{log.path}: frame {index} is unreadable ({cause})"


def run(args) -> int:
    log = open_log_for("replay", args.log)
    if log.frame_count == 0:
        raise UserError(f"{log.path}: no readable frames" + (" (the log was recovered, see the warnings above)"
                                                              if log.recovered else ""))
    chosen = select_frames(args.frames, log.frame_count, log.path)

    save = args.save
    if save is None and not args.spawn and args.connect is None:
        save = log.path.with_suffix(".rrd")
    if save is not None and save.resolve() == log.path.resolve():
        raise UserError(f"--save {save}: is the log being replayed")
    urls = []
    if args.spawn:
        urls.append(DEFAULT_VIEWER_URL)
    if args.connect is not None and viewer_url(args.connect) not in urls:
        urls.append(viewer_url(args.connect))
        check_viewer_listening(urls[-1])
    tmp = _temporary_rrd(save) if save is not None else None

    started = time.perf_counter()
    try:
        if args.spawn:
            _spawn_viewer()
        sinks = ([rr.FileSink(tmp)] if tmp is not None else []) + [rr.GrpcSink(url) for url in urls]
        replayed, skipped = _stream(log, chosen, sinks, quiet=args.quiet)
        if tmp is not None:
            os.replace(tmp, save)
            tmp = None
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
    wall = time.perf_counter() - started

    if skipped:
        # a recovered log is known to end early; a finalised one that cannot be read is damage worth a failure
        print(f"clothsim replay: warning: {_ranges(skipped)} unreadable, skipped: {skipped[0][1]}", file=sys.stderr)
    rate = len(replayed) / wall if wall > 0 else float("inf")
    places = ([f"{save} ({save.stat().st_size / 1e6:.2f} MB)"] if save is not None else []) + urls
    print(f"{', '.join(places)}: {len(replayed)} frames replayed ({_span(replayed)}) in {wall:.2f} s "
          f"({rate:.0f} frames/s)" + (f", {len(skipped)} skipped" if skipped else "")
          + (", from a recovered log" if log.recovered else ""))
    return EXIT_FAILURE if skipped and not log.recovered else 0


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
            if not replayed and not pending:  # the first readable frame places the camera and the planes
                center = frame.positions.mean(axis=0)
                rec.set_sinks(*sinks, default_blueprint=default_blueprint(tuple(float(c) for c in center)))
                rec.send_recording_name(log.path.stem)
                log_static(rec, log, center)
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
                [log.frame_times[i] for i in indices], pinned)
    replayed.extend(indices)
    pending.clear()


def _span(frames: list) -> str:
    if len(frames) == 1:
        return f"frame {frames[0]}"
    step = frames[1] - frames[0]
    return f"frames {frames[0]}..{frames[-1]}" + (f" every {step}" if step != 1 else "")


def _ranges(skipped: list) -> str:
    """[(3, _), (4, _), (9, _)] -> 'frames 3..4, 9'"""
    runs, frames = [], [i for i, _ in skipped]
    for i in frames:
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    text = ", ".join(f"{a}..{b}" if b > a else f"{a}" for a, b in runs[:5]) + (", ..." if len(runs) > 5 else "")
    return ("frame " if len(frames) == 1 else "frames ") + text
