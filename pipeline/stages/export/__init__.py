"""Stage: a log's cloth in other tools' formats. `export_log(log, fmt, out, frames)` writes it; the command is
pipeline/cli/export.py.

  usd.py       one .usdc/.usda: a UsdGeom.Mesh with time-sampled points and normals, for Blender and Houdini
  obj.py       an OBJ per frame (v, vt, vn, f) and an .mtl, formatted with numpy (text.py)
  ply.py       a binary PLY per frame
  foxglove.py  an MCAP of foxglove.SceneUpdate / FrameTransform, which Foxglove's 3D panel draws (protowire.py)
  frames.py    --frames, and reading a frame with a one-line error
  geometry.py  the colliders' shapes, shared by the formats
  output.py    the temporary name beside the destination, renamed at the end; --force

Each format module has SUFFIX (a file's suffix, or "" for a folder of numbered files), check_available(),
optionally check_out(path), and `write(log, frames, path, tick)`, which reads frames only through
`read_frame` and calls tick() after each."""
from __future__ import annotations

import importlib
import time
from dataclasses import dataclass
from pathlib import Path

from pipeline.errors import UserError
from pipeline.progress import progress
from pipeline.stages.export.frames import read_frame, select_frames
from pipeline.stages.export.output import Output

FORMATS = {"usd": "pipeline.stages.export.usd", "obj": "pipeline.stages.export.obj",
           "ply": "pipeline.stages.export.ply", "foxglove": "pipeline.stages.export.foxglove"}


@dataclass
class ExportReport:
    path: Path
    format: str
    frames: range
    wall: float  # seconds, the whole export
    size_bytes: int
    files: int


def format_module(fmt: str):
    """The module writing `fmt`; an unknown format or a missing optional library is a one-line UserError."""
    if fmt not in FORMATS:
        raise UserError(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")
    module = importlib.import_module(FORMATS[fmt])
    module.check_available()
    return module


def default_out(log_path: Path, fmt: str) -> Path:
    """Beside the log: LOG.usdc, LOG_obj/, LOG_ply/, LOG.foxglove.mcap."""
    module = format_module(fmt)
    stem = log_path.with_suffix("")
    return stem.with_name(stem.name + module.SUFFIX) if module.SUFFIX else stem.with_name(f"{stem.name}_{fmt}")


def export_log(log, fmt: str, out: Path | None, frames: range, force: bool = False,
               quiet: bool = False) -> ExportReport:
    """Write the chosen frames of an open log as `fmt` to `out` (default beside the log): under a temporary
    name, renamed at the end, so a failed or interrupted export leaves nothing under the final name."""
    module = format_module(fmt)
    out = Path(out) if out is not None else default_out(log.path, fmt)
    if out.resolve() == log.path.resolve():
        raise UserError(f"--out {out}: is the log being exported")
    if hasattr(module, "check_out"):
        module.check_out(out)
    started = time.perf_counter()
    with Output(out, folder=not module.SUFFIX, force=force) as target, \
            progress(total=len(frames), desc=f"{log.path.stem} -> {fmt}", unit="frame", disable=quiet) as bar:
        module.write(log, frames, target.tmp, lambda: bar.update(1))
        target.commit()
    size, files = target.size()
    return ExportReport(out, fmt, frames, time.perf_counter() - started, size, files)


__all__ = ["FORMATS", "ExportReport", "default_out", "export_log", "format_module", "read_frame", "select_frames"]
