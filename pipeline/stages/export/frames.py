"""Which frames an export takes (--frames), and reading one: a frame that breaks the log's contract or cannot be
read stops the export with one line, and nothing is written."""
from __future__ import annotations

import re
from pathlib import Path

from pipeline.errors import UserError
from pipeline.stages.logs import malformed


def select_frames(spec: str | None, frame_count: int, path: Path) -> range:
    """--frames as a Python slice of the log's frames: A:B, A:B:STEP, or a single N (negatives from the end)."""
    everything = range(frame_count)
    if frame_count == 0:
        raise UserError(f"{path}: the log holds no frames")
    if spec is None:
        return everything
    match = re.fullmatch(r"\s*(-?\d+)?\s*(?::\s*(-?\d+)?\s*(?::\s*(\d+)?\s*)?)?", spec)
    if not match or not spec.strip():
        raise UserError(f"--frames {spec!r}: expected A:B, A:B:STEP or N (frame numbers)")
    start, stop, step = (None if g is None else int(g) for g in match.groups())
    if ":" not in spec:
        stop = None if start == -1 else start + 1
    if step == 0:
        raise UserError(f"--frames {spec!r}: STEP must be at least 1")
    chosen = everything[slice(start, stop, step)]
    if not chosen:
        raise UserError(f"--frames {spec!r}: selects no frame of {path}, which has {frame_count} "
                        f"(0..{frame_count - 1})")
    return chosen


def read_frame(log, index: int):
    """Frame `index`, or a one-line UserError: a log that breaks the contract (exit 2) or a frame that cannot be
    read (exit 2: an export with a hole in it is not written at all)."""
    return _read(log.frame, log, index)


def read_stats(log, index: int) -> dict:
    """The solver stats of frame `index`, with read_frame's errors."""
    return _read(log.stats, log, index)


def _read(read, log, index: int):
    try:
        return read(index)
    except Exception as exc:
        malformed(exc)
        detail = (str(exc).splitlines() or [""])[0]
        raise UserError(f"{log.path}: frame {index} is unreadable ({exc.__class__.__name__}"
                        f"{': ' + detail if detail else ''}); nothing exported") from None
