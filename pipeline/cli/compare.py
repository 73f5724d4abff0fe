"""`clothsim compare A.mcap B.mcap`: are two logs the same run, frame by frame (pipeline.stages.compare)?

Exit 0 when every compared frame is within the tolerance, 1 when one is not (the last line names the first such
frame and its vertex), 2 when the logs cannot be compared."""
from __future__ import annotations

import json
import math
from pathlib import Path

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.progress import progress
from pipeline.stages.compare import DEFAULT_TOLERANCE_M, compare_logs, plot_comparison, select_frames
from pipeline.stages.logs import open_log_for


FRAME_ROWS = 20  # rows of the frame table, unless --all-frames


def register(sub, help_line: str) -> None:
    p = sub.add_parser("compare", help=help_line,
                       description="Compare two logs frame by frame (aligned by frame index, sim_time checked): "
                                   "per frame the largest and the RMS distance between the same vertex in A and B, "
                                   "the first frame beyond the tolerance, and why they may differ (the scene keys, "
                                   "solver settings and versions that differ, the solver statistics' drift). "
                                   "Exit 0: every frame within the tolerance; 1: one is not; 2: the logs cannot "
                                   "be compared.")
    p.add_argument("a", type=Path, metavar="A.mcap", help="the log taken as right (a golden log, say)")
    p.add_argument("b", type=Path, metavar="B.mcap", help="the log checked against it")
    p.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE_M, metavar="METRES",
                   help=f"largest allowed distance of any vertex in any frame (default {DEFAULT_TOLERANCE_M:g} m)")
    p.add_argument("--frames", metavar="A:B",
                   help="compare frames A..B-1 of the common ones (a Python slice, A:B:STEP, or one frame N)")
    p.add_argument("--plot", type=Path, metavar="OUT.png", help="also draw max and RMS distance against frame")
    p.add_argument("--rrd", type=Path, metavar="OUT.rrd",
                   help="also write B on rerun's timeline, each vertex coloured by its distance from A")
    p.add_argument("--all-frames", action="store_true",
                   help=f"a row for every frame (default: at most {FRAME_ROWS}, and one line when all are identical)")
    p.add_argument("--json", action="store_true", help="machine-readable output (everything, every frame)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _value(v) -> str:
    return json.dumps(v) if isinstance(v, (list, dict, bool)) or v is None else str(v)


def _differences(label: str, items: list) -> str:
    if not items:
        return f"{label:<9} same"
    keys = "; ".join(f"{k} {_value(a)} -> {_value(b)}" for k, a, b in items[:8])
    more = f"; and {len(items) - 8} more" if len(items) > 8 else ""
    return f"{label:<9} {len(items)} key{' differs' if len(items) == 1 else 's differ'}: {keys}{more}"


def table_rows(frames: list, tolerance: float, limit: int | None) -> list:
    """The frames the table shows: all of them up to `limit` (None: no limit); past it the first and the last,
    the first beyond the tolerance, the worst, and evenly spaced ones between, in frame order."""
    if limit is None or len(frames) <= limit:
        return frames
    beyond = next((i for i, f in enumerate(frames) if f.max > tolerance), 0)
    worst = max(range(len(frames)), key=lambda i: frames[i].max)
    keep = {0, len(frames) - 1, beyond, worst}
    others = [i for i in range(len(frames)) if i not in keep]
    wanted = max(limit - len(keep), 0)  # evenly spaced among the others: distinct, as there are more of them
    keep.update(others[round(k * (len(others) - 1) / max(wanted - 1, 1))] for k in range(wanted))
    return [frames[i] for i in sorted(keep)]


def report(c, rows: int | None = FRAME_ROWS) -> str:
    """What compare prints above its verdict; rows: how many rows of the frame table at most (None: all)."""
    lines = [f"A  {c.a}  ({c.grid[0]}x{c.grid[1]}, {c.frame_counts[0]} frames)",
             f"B  {c.b}  ({c.grid[0]}x{c.grid[1]}, {c.frame_counts[1]} frames)",
             _differences("scene", c.scene_differences), _differences("solver", c.solver_differences),
             _differences("versions", c.version_differences)]
    drift = [d for d in c.stats_drift if d.largest > 0]
    lines.append("stats     " + ("the same in every frame" if not drift else "largest |B - A|: " + "; ".join(
        f"{d.field} {d.largest:.3g} at frame {d.frame} ({d.a:.4g} -> {d.b:.4g})" for d in drift)))
    a_ms, b_ms = (t * 1e3 for t in c.wall_time_median)
    if math.isfinite(a_ms) and math.isfinite(b_ms):
        lines.append(f"wall time median per frame: A {a_ms:.3g} ms, B {b_ms:.3g} ms")
    if c.frame_counts[0] != c.frame_counts[1]:
        lines.append(f"frames    A has {c.frame_counts[0]}, B {c.frame_counts[1]}: only the common ones are compared")
    if rows is not None and all(f.max == 0 for f in c.frames):
        lines.append(f"frames    every vertex of the {len(c.frames)} compared frames is where it is in A (0 m)")
        return "\n".join(lines)
    shown = table_rows(c.frames, c.tolerance, rows)
    lines.append(f"{'frame':>7} {'sim_time':>9} {'max (m)':>10} {'rms (m)':>10}  largest at")
    for f in shown:
        mark = "  beyond" if f.max > c.tolerance else ""
        where = c.vertex_name(f.vertex) if f.max > 0 else "-"
        lines.append(f"{f.frame:>7} {f.sim_time:>9.4f} {f.max:>10.3g} {f.rms:>10.3g}  {where}{mark}")
    if len(shown) < len(c.frames):
        lines.append(f"({len(shown)} of the {len(c.frames)} frames: the first, the last, the first beyond the "
                     "tolerance, the worst, and evenly between; --all-frames, --json or --plot for every one)")
    return "\n".join(lines)


def verdict(c) -> str:
    return ("OK: " if c.within else "DIFFERENT: ") + c.verdict()


def run(args) -> int:
    a = open_log_for("compare", args.a)
    b = open_log_for("compare", args.b)
    for log in (a, b):
        if log.frame_count == 0:
            raise UserError(f"cannot compare: {log.path} holds no frames")
    chosen = select_frames(args.frames, min(a.frame_count, b.frame_count))
    recording = None
    if args.rrd is not None:
        from pipeline.stages.compare_rrd import DistanceRecording
        recording = DistanceRecording(args.rrd, b, args.tolerance)
    try:
        with progress(total=len(chosen), desc="compare", unit="frame", disable=args.quiet) as bar:
            def on_frame(fa, fb, distance):
                bar.update(1)
                if recording is not None:
                    recording.add(fb, distance)
            comparison = compare_logs(a, b, args.tolerance, chosen, on_frame=on_frame)
        if recording is not None:
            recording.finish()
            recording = None
    finally:
        if recording is not None:
            recording.abandon()
    if args.plot is not None:
        try:
            args.plot.parent.mkdir(parents=True, exist_ok=True)
            plot_comparison(comparison, args.plot)
        except OSError as exc:
            raise UserError(f"--plot {args.plot}: cannot write: {exc.strerror or exc}", code=EXIT_FAILURE) from None
    if args.json:
        print(json.dumps(comparison.to_dict(), indent=1))
    else:
        print(report(comparison, None if args.all_frames else FRAME_ROWS))
        written = [str(p) for p in (args.plot, args.rrd) if p is not None]
        if written:
            print("wrote " + ", ".join(written))
        print(verdict(comparison))
    return 0 if comparison.within else EXIT_FAILURE
