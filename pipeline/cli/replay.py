"""`clothsim replay LOG.mcap`: put a log on rerun's timeline (pipeline.stages.replay)."""
from __future__ import annotations

import sys
from pathlib import Path

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.stages import frames
from pipeline.stages.logs import open_log_for
from pipeline.stages.replay import replay_log
from pipeline.stages.replay_follow import DEFAULT_STALL_S, follow_log
from pipeline.stages.rerun_viewer import DEFAULT_VIEWER_URL, not_listening, viewer_url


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
    p.add_argument("--follow", action="store_true",
                   help="the log is still being written (by simulate, here or on another machine): stream each "
                        "frame as it lands and stop once the log is finalised. A new log is written in place; a "
                        "run replacing one with --force writes a side name it prints: follow that")
    p.add_argument("--follow-timeout", type=float, default=DEFAULT_STALL_S, metavar="SECONDS",
                   help=f"with --follow, give up when the log has not grown for this long "
                        f"(default {DEFAULT_STALL_S:g}: its writer was killed)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def select_frames(spec: str | None, frame_count: int, path: Path) -> range:
    return frames.select_frames(spec, frame_count, f"{path}, which has {frame_count}")


def viewers(args) -> list:
    urls = []
    if args.spawn:
        urls.append(DEFAULT_VIEWER_URL)
    if args.connect is not None and viewer_url(args.connect) not in urls:
        urls.append(viewer_url(args.connect))
        reason = not_listening(urls[-1])
        if reason:
            raise UserError(f"--connect {urls[-1]}: {reason}; start one with `rerun` or use --spawn",
                            code=EXIT_FAILURE)
    return urls


def run(args) -> int:
    if args.follow:
        return follow(args)
    log = open_log_for("replay", args.log)
    if log.frame_count == 0:
        raise UserError(f"{log.path}: no readable frames" + (" (the log was recovered, see the warnings above)"
                                                              if log.recovered else ""))
    chosen = select_frames(args.frames, log.frame_count, log.path)
    save = args.save
    if save is None and not args.spawn and args.connect is None:
        save = log.path.with_suffix(".rrd")
    urls = viewers(args)

    result = replay_log(log, chosen, save, urls, spawn=args.spawn, quiet=args.quiet)

    skipped = result.skipped
    if skipped:
        # a recovered log is known to end early; a finalised one that cannot be read is damage worth a failure
        print(f"clothsim replay: warning: {_ranges(skipped)} unreadable, skipped: {skipped[0][1]}", file=sys.stderr)
    _summary(save, urls, result, log)
    return EXIT_FAILURE if skipped and not log.recovered else 0


def follow(args) -> int:
    if args.frames is not None:
        raise UserError("--frames: not with --follow, which replays every frame as it is written")
    if not args.follow_timeout > 0:
        raise UserError(f"--follow-timeout: must be a positive number of seconds, got {args.follow_timeout}")
    save = args.save
    if save is None and not args.spawn and args.connect is None:
        save = args.log.with_suffix(".rrd")
    urls = viewers(args)
    result, log = follow_log(args.log, save, urls, spawn=args.spawn, quiet=args.quiet, stall_s=args.follow_timeout,
                             warn=lambda line: print(line, file=sys.stderr))
    _summary(save, urls, result, log)
    return 0 if log.finalised else EXIT_FAILURE


def _summary(save, urls: list, result, log) -> None:
    replayed, skipped = result.replayed, result.skipped
    rate = len(replayed) / result.wall if result.wall > 0 else float("inf")
    places = ([f"{save} ({save.stat().st_size / 1e6:.2f} MB)"] if save is not None else []) + urls
    print(f"{', '.join(places)}: {len(replayed)} frames replayed ({_span(replayed)}) in {result.wall:.2f} s "
          f"({rate:.0f} frames/s)" + (f", {len(skipped)} skipped" if skipped else "")
          + (", from a recovered log" if log.recovered else ""))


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
