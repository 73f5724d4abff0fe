"""`clothsim export LOG.mcap --format usd|obj|ply|foxglove`: the cloth for other tools (pipeline.stages.export)."""
from __future__ import annotations

from pathlib import Path

from pipeline.stages.export import FORMATS, export_log, format_module, select_frames
from pipeline.stages.logs import open_log_for


def register(sub, help_line: str) -> None:
    p = sub.add_parser(
        "export", help=help_line,
        description="Write a log's cloth (and its colliders) for other tools: usd (one .usdc/.usda for Blender "
                    "and Houdini, animated by time samples; needs `pip install 'clothsim[usd]'`), obj or ply (a "
                    "folder with one file per frame, numbered by log frame), foxglove (an MCAP of foxglove "
                    "SceneUpdates that Foxglove's 3D panel draws, with the solver stats copied).")
    p.add_argument("log", type=Path, metavar="LOG.mcap", help="a log written by clothsim simulate")
    p.add_argument("--format", required=True, metavar="FORMAT", help=f"one of {', '.join(FORMATS)}")
    p.add_argument("--out", type=Path, metavar="PATH",
                   help="the file (usd: .usdc, .usda or .usd; foxglove: .mcap) or, for obj and ply, the folder; "
                        "default beside the log: LOG.usdc, LOG_obj/, LOG_ply/, LOG.foxglove.mcap")
    p.add_argument("--frames", metavar="A:B:STEP",
                   help="export frames A..B-1 every STEP-th (Python slice: either end may be left out, negatives "
                        "count from the end; a single N is frame N alone); default every frame")
    p.add_argument("--force", action="store_true", help="replace an earlier export at --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    format_module(args.format)  # an unknown format or a missing optional library, before the log is opened
    log = open_log_for("export", args.log)
    frames = select_frames(args.frames, log.frame_count, log.path)
    report = export_log(log, args.format, args.out, frames, force=args.force, quiet=args.quiet)
    rate = len(frames) / report.wall if report.wall > 0 else float("inf")
    span = f"frame {frames[0]}" if len(frames) == 1 else \
        f"frames {frames[0]}..{frames[-1]}" + (f" every {frames.step}" if frames.step != 1 else "")
    what = f"{report.files} files, " if report.files > 1 else ""
    print(f"{report.path}: {len(frames)} {args.format} frames ({span}) in {report.wall:.2f} s ({rate:.0f} frames/s), "
          f"{what}{report.size_bytes / 1e6:.2f} MB" + (", from a recovered log" if log.recovered else ""))
    return 0
