"""Which frames an export takes (--frames), and reading one: a frame that breaks the log's contract or cannot be
read stops the export with one line, and nothing is written."""
from __future__ import annotations

from pathlib import Path

from pipeline.errors import UserError
from pipeline.stages import frames
from pipeline.stages.logs import malformed


def select_frames(spec: str | None, frame_count: int, path: Path) -> range:
    """--frames over the log's frames (pipeline.stages.frames); a log with none is an error."""
    if frame_count == 0:
        raise UserError(f"{path}: the log holds no frames")
    return frames.select_frames(spec, frame_count, f"{path}, which has {frame_count}")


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
