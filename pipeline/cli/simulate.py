"""`clothsim simulate SCENE`: run a scene and stream every frame to an MCAP log (pipeline.stages.simulate)."""
from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

from pipeline.errors import EXIT_DIVERGED, EXIT_FAILURE, EXIT_INTERRUPTED, UserError
from pipeline.progress import progress
from pipeline.stages.log_target import LogTarget
from pipeline.stages.rerun_viewer import DEFAULT_VIEWER_URL, viewer_url
from pipeline.stages.simulate import DIVERGED, INTERRUPTED, integrator_of, resolve_substeps, run_to_log
from schemas.log import COMPRESSIONS, DEFAULT_COMPRESSION, BackgroundLogWriter, LogWriter
from schemas.scene import SceneError, load_scene, scene_source
from sim.integrators import INTEGRATORS

DEFAULT_DURATION = 2.0
EXIT_CODES = {DIVERGED: EXIT_DIVERGED, INTERRUPTED: EXIT_INTERRUPTED}


def register(sub, help_line: str) -> None:
    p = sub.add_parser("simulate", help=help_line,
                       description="Run a scene (a built-in name such as pinned2, or a path to a JSON file) and "
                                   "write every frame's positions and normals to an MCAP log.")
    p.add_argument("scene", help="built-in scene name (pinned2, pinned4, sphere, plane, selfCollision) or a .json path")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--frames", type=int, metavar="N", help="frames to write, frame 0 included")
    length.add_argument("--duration", type=float, metavar="SECONDS",
                        help=f"simulated seconds (default {DEFAULT_DURATION:g})")
    p.add_argument("--out", type=Path, metavar="LOG.mcap", help="output log (default out/logs/SCENE.mcap)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="override a scene key, e.g. --set cloth.ks=50000 --set simulation.self_collision=false")
    p.add_argument("--integrator", choices=sorted(INTEGRATORS), help="overrides simulation.integrator")
    p.add_argument("--threads", type=int, metavar="N",
                   help="numba threads for the solver (default: every core, and each frame on one thread "
                        "instead whenever that is faster, as on a busy machine; 1 never starts threads)")
    p.add_argument("--log-thread", action="store_true",
                   help="encode and compress the log on a thread of its own, beside the solver (the same bytes; "
                        "on a 2-core machine it measured no faster than writing inline, so it is off)")
    p.add_argument("--compression", choices=sorted(COMPRESSIONS), default=DEFAULT_COMPRESSION,
                   help=f"the log's chunk compression (default {DEFAULT_COMPRESSION}: 5x faster than zstd on "
                        f"cloth frames, whose files are 20 %% smaller)")
    p.add_argument("--force", action="store_true",
                   help="replace an existing log: the run writes beside it (a name it prints) and renames its log "
                        "over the old one only when complete, so an interrupted, diverged or killed run leaves "
                        "the old log as it was")
    p.add_argument("--spawn", action="store_true", help="watch the run live: start a rerun viewer and stream each "
                                                        "frame to it as it is simulated (the log is the same)")
    p.add_argument("--connect", nargs="?", const=DEFAULT_VIEWER_URL, metavar="ADDR",
                   help=f"watch the run live in a running viewer: a rerun+http:// URL, HOST:PORT or PORT "
                        f"(default {DEFAULT_VIEWER_URL}; bare --connect goes after SCENE)")
    p.add_argument("--view-every", type=int, default=1, metavar="K",
                   help="with --spawn/--connect, send every K-th frame to the viewer (the log keeps them all)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def frame_count(args, fps: float) -> int:
    if args.frames is not None:
        if args.frames < 1:
            raise UserError(f"--frames: must be at least 1, got {args.frames}")
        return args.frames
    duration = DEFAULT_DURATION if args.duration is None else args.duration
    if not duration >= 0 or duration == float("inf"):
        raise UserError(f"--duration: must be a finite number of seconds >= 0, got {duration}")
    return int(round(duration * fps)) + 1


def live_view(args):
    """The live view asked for, or None."""
    if args.view_every < 1:
        raise UserError(f"--view-every: must be at least 1, got {args.view_every}")
    if not args.spawn and args.connect is None:
        return None
    from pipeline.stages.live_view import LiveView
    from pipeline.stages.rerun_viewer import DEFAULT_VIEWER_URL as spawned
    urls = [spawned] if args.spawn else []
    if args.connect is not None and viewer_url(args.connect) not in urls:
        urls.append(viewer_url(args.connect))
    return LiveView(urls, spawn=args.spawn, every=args.view_every)


class StopFlag:
    """SIGINT sets a flag; the loop finishes the frame in hand and finalises the log. A second Ctrl-C stops now."""

    def __init__(self):
        self.raised = False

    def __enter__(self):
        self._old = signal.signal(signal.SIGINT, self._handle)
        if hasattr(signal, "SIGXFSZ"):  # a file-size limit should fail the write, not kill the process
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        return self

    def _handle(self, *_):
        if self.raised:
            raise KeyboardInterrupt
        self.raised = True

    def __exit__(self, *exc):
        signal.signal(signal.SIGINT, self._old)


def use_threads(count: int | None) -> None:
    if count is None:
        return
    import numba
    if not 1 <= count <= numba.config.NUMBA_NUM_THREADS:
        raise UserError(f"--threads: must be 1..{numba.config.NUMBA_NUM_THREADS} (NUMBA_NUM_THREADS), got {count}")
    numba.set_num_threads(count)


def run(args) -> int:
    use_threads(args.threads)
    try:
        scene, scene_path = load_scene(args.scene, args.overrides)
    except SceneError as exc:
        raise UserError(str(exc)) from None
    integrator = integrator_of(scene, args.integrator)
    fps = float(scene["simulation"]["frames_per_sec"])
    count = frame_count(args, fps)
    out = args.out or Path("out") / "logs" / f"{scene_path.stem}.mcap"  # where the Makefile writes too
    choice = resolve_substeps(scene, str(scene_path), integrator, count)
    if choice is not None:
        print(f"simulation_steps auto: {choice.substeps} substeps per frame for {integrator}: {choice.reason}",
              file=sys.stderr)

    view = live_view(args)
    target = LogTarget(out, args.force)
    if target.replacing:
        print(f"clothsim simulate: writing {target.writing}; it replaces {out} once the run is complete",
              file=sys.stderr)
    if view is not None:
        cloth = scene["cloth"]
        view.start(target.writing, scene_path.stem, cloth["num_width_points"] * cloth["num_height_points"])
    writer = (BackgroundLogWriter if args.log_thread else LogWriter)(target.stream, compression=args.compression)
    started = time.perf_counter()
    try:
        with StopFlag() as stop, progress(total=count, desc=scene_path.stem, unit="frame",
                                          disable=args.quiet) as bar:
            def on_frame(frame):
                bar.update(1)
                if view is not None:
                    view.on_frame(frame)
            result = run_to_log(scene, scene_source(scene_path), count, writer, integrator=integrator,
                                choice=choice, stop=lambda: stop.raised, on_frame=on_frame)
        wall = time.perf_counter() - started
        note = target.finish(result.status)
    except OSError as exc:
        target.abandon()
        kept = f"; {out} is left as it was" if target.replacing else "; the log is incomplete"
        raise UserError(f"{target.writing}: write failed after {writer.frames_written} frames: "
                        f"{exc.strerror or exc}{kept}", code=EXIT_FAILURE) from None
    finally:
        if view is not None:
            view.close(target.result_path)  # the finished log's own text, once it is where it stays
    if view is not None and view.lost is None:
        print(f"clothsim simulate: live view: {view.sent} frames sent to {', '.join(view.urls)}"
              + (f", {view.dropped} dropped while the viewer was behind" if view.dropped else ""), file=sys.stderr)
    if note:
        print(f"clothsim simulate: {note}", file=sys.stderr)

    simulated = max(result.frames_written - 1, 0) / fps
    solving = wall - result.warm_up_s - result.setup_s
    rtf = simulated / solving if solving > 0 else float("inf")
    if result.reason:
        print(f"clothsim simulate: {result.status}: {result.reason}", file=sys.stderr)
    elif result.started_inside:
        print(f"clothsim simulate: note: {result.started_inside}, a closed mesh that pushed them out to its surface",
              file=sys.stderr)
    picked = f", {result.model.substeps} substeps chosen by auto" if choice is not None else ""
    # Writing inline, the log's share is measured exactly; on the writer thread only the hand-over is.
    log_share = f", {100 * result.log_s / solving:.1f} % of it writing the log" if solving > 0 else ""
    built = "the model and its mesh grids" if result.model.meshes else "the model"
    print(f"{target.result_path or target.writing}: {result.frames_written} frames, {simulated:.3f} s simulated in {wall:.2f} s wall "
          f"({rtf:.2f}x real time{picked}{log_share}, after {result.setup_s:.2f} s building {built} and {result.warm_up_s:.2f} s loading the kernels), "
          f"{target.size_bytes / 1e6:.2f} MB")
    code = EXIT_CODES.get(result.status, 0)
    if view is not None and view.stuck:  # rerun would wait at exit for the viewer that takes nothing: leave now
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code
