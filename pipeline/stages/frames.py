"""`--frames` as the commands that read logs take it: a Python slice of the frames, A:B, A:B:STEP or a single
N, either end optional, negatives counting from the end (render has its own, older form in render_settings)."""
from __future__ import annotations

import re

from pipeline.errors import UserError

_SLICE = re.compile(r"\s*(-?\d+)?\s*(?::\s*(-?\d+)?\s*(?::\s*(\d+)?\s*)?)?")


def select_frames(spec: str | None, count: int, of: str) -> range:
    """The frames of range(count) that `spec` selects; `of` names them in the error of an empty selection,
    e.g. "logs/a.mcap, which has 91" or "the 91 common frames"."""
    everything = range(count)
    if spec is None:
        return everything
    match = _SLICE.fullmatch(spec)
    if not match or not spec.strip():
        raise UserError(f"--frames {spec!r}: expected A:B, A:B:STEP or N (frame numbers)")
    start, stop, step = (None if g is None else int(g) for g in match.groups())
    if ":" not in spec:  # a single frame
        stop = None if start == -1 else start + 1
    if step == 0:
        raise UserError(f"--frames {spec!r}: STEP must be at least 1")
    chosen = everything[slice(start, stop, step)]
    if not chosen:
        raise UserError(f"--frames {spec!r}: selects no frame of {of} (0..{count - 1})")
    return chosen
