"""Stage 1: `clothsim simulate` runs a scene and streams every frame to an MCAP log."""
from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

from pipeline.errors import EXIT_DIVERGED, EXIT_FAILURE, EXIT_INTERRUPTED, UserError
from pipeline.progress import progress
from schemas.log import LogWriter, atomic_exclusive_open
from schemas.scene import SceneError, load_scene, scene_source
from sim import SimulationDiverged, Simulator, build_model
from sim.integrators import INTEGRATORS

DEFAULT_DURATION = 2.0


def register(sub, help_line: str) -> None:
    p = sub.add_parser("simulate", help=help_line,
                       description="Run a scene (a built-in name such as pinned2, or a path to a JSON file) and "
                                   "write every frame's positions and normals to an MCAP log.")
    p.add_argument("scene", help="built-in scene name (pinned2, pinned4, sphere, plane, selfCollision) or a .json path")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--frames", type=int, metavar="N", help="frames to write, frame 0 included")
    length.add_argument("--duration", type=float, metavar="SECONDS",
                        help=f"simulated seconds (default {DEFAULT_DURATION:g})")
    p.add_argument("--out", type=Path, metavar="LOG.mcap", help="output log (default logs/SCENE.mcap)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="override a scene key, e.g. --set cloth.ks=50000 --set simulation.self_collision=false")
    p.add_argument("--integrator", choices=sorted(INTEGRATORS), help="overrides simulation.integrator")
    p.add_argument("--force", action="store_true", help="overwrite an existing log")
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


def prepare_output(path: Path, force: bool):
    if path.exists() and not force:
        raise UserError(f"{path}: already exists (use --force to overwrite)")
    if path.is_dir():
        raise UserError(f"{path}: is a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return atomic_exclusive_open(path, force)
    except OSError as exc:
        raise UserError(f"{path}: cannot write: {exc.strerror or exc}", code=EXIT_FAILURE) from None


def versions() -> dict:
    import numba
    import numpy
    from pipeline.cli import _version
    return {"clothsim": _version(), "numpy": numpy.__version__, "numba": numba.__version__}


class _StopFlag:
    """SIGINT sets a flag; the loop finishes the frame in hand and finalises the log."""

    def __init__(self):
        self.raised = False

    def __enter__(self):
        self._old = signal.signal(signal.SIGINT, self._handle)
        if hasattr(signal, "SIGXFSZ"):  # a file-size limit should fail the write, not kill the process
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        return self

    def _handle(self, *_):
        if self.raised:  # a second Ctrl-C: stop now
            raise KeyboardInterrupt
        self.raised = True

    def __exit__(self, *exc):
        signal.signal(signal.SIGINT, self._old)


def solver_settings(model, integrator: str) -> dict:
    return {"integrator": integrator, "substeps": model.substeps, "dt": model.dt,
            "frames_per_sec": model.frames_per_sec, "stretch_limit": 1.1,
            "self_collision": model.self_collision, "enabled_springs": list(model.enabled_kinds)}


def resolve_substeps(scene, scene_path, integrator: str, count: int):
    """simulation_steps "auto": the fewest substeps stable for the integrator and within simulation.tolerance,
    from short trial runs (sim.stability). Returns (substeps, or None for the scene's own; the choice)."""
    settings = scene["simulation"]
    if settings["simulation_steps"] != "auto":
        return None, None
    from sim.stability import choose_substeps
    horizon = min(0.5, max(count - 1, 1) / float(settings["frames_per_sec"]))
    try:
        choice = choose_substeps(scene, integrator, float(settings["tolerance"]), horizon=horizon)
    except ValueError as exc:
        raise UserError(f"{scene_path}: simulation.simulation_steps: auto: {exc}") from None
    print(f"simulation_steps auto: {choice.substeps} substeps per frame for {integrator}: {choice.reason}",
          file=sys.stderr)
    return choice.substeps, choice


def run(args) -> int:
    try:
        scene, scene_path = load_scene(args.scene, args.overrides)
    except SceneError as exc:
        raise UserError(str(exc)) from None
    integrator = args.integrator or scene["simulation"].get("integrator", "verlet")
    fps = float(scene["simulation"]["frames_per_sec"])
    count = frame_count(args, fps)
    out = args.out or Path("logs") / f"{scene_path.stem}.mcap"
    substeps, choice = resolve_substeps(scene, scene_path, integrator, count)
    model = build_model(scene, substeps)
    simulator = Simulator(model, integrator)

    stream = prepare_output(out, args.force)
    status, reason, code = "complete", "", 0
    started = time.perf_counter()
    writer = LogWriter(stream)
    try:
        with _StopFlag() as stop, progress(total=count, desc=scene_path.stem, unit="frame",
                                           disable=args.quiet) as bar:
            solver = solver_settings(model, integrator)
            if choice is not None:
                solver["substeps_auto"] = choice.reason
            writer.write_header(scene, solver, scene_source(scene_path), versions(),
                                model.num_width_points, model.num_height_points, model.triangles, model.uvs,
                                model.pinned_indices)
            try:
                for frame in simulator.frames(count):
                    writer.write_frame(frame.index, frame.sim_time, frame.positions, frame.normals, frame.stats)
                    bar.update(1)
                    if stop.raised:
                        status, reason, code = "interrupted", f"stopped by the user after frame {frame.index}", \
                            EXIT_INTERRUPTED
                        break
            except SimulationDiverged as exc:
                status, code = "diverged", EXIT_DIVERGED
                reason = (f"{exc}; the log keeps frames 0..{exc.frame - 1}. Use more substeps "
                          f"(--set simulation.simulation_steps=N, now {model.substeps}) or a stable integrator")
        writer.close(status, reason)
        stream.close()
    except OSError as exc:
        try:
            stream.close()
        except OSError:
            pass
        raise UserError(f"{out}: write failed after {writer.frames_written} frames: {exc.strerror or exc}; "
                        f"the log is incomplete", code=EXIT_FAILURE) from None

    wall = time.perf_counter() - started
    frames = writer.frames_written
    simulated = max(frames - 1, 0) / fps
    size = out.stat().st_size
    rtf = simulated / wall if wall > 0 else float("inf")
    if status != "complete":
        print(f"clothsim simulate: {status}: {reason}", file=sys.stderr)
    picked = f", {model.substeps} substeps chosen by auto" if choice is not None else ""
    print(f"{out}: {frames} frames, {simulated:.3f} s simulated in {wall:.2f} s wall "
          f"({rtf:.2f}x real time{picked}), {size / 1e6:.2f} MB")
    return code
