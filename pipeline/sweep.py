"""`clothsim sweep`: simulate every combination of some scene parameters, render one frame of each and put
them side by side, like the write-up's comparison tables.

    clothsim sweep sphere --vary cloth.ks=500,5000,50000 --vary cloth.density=10,150 --frame 90 \\
        --shader normal --view top --out DIR
    clothsim sweep writeup-sphere-ks              # a preset from sweeps/ (format: pipeline/sweep_spec.py)
    clothsim sweep writeup-sphere-ks --executor dask://HOST:PORT [--store /shared/logs]

DIR gets logs/ (one MCAP log per distinct simulation, named by the hash of its normalised scene plus its
values), tiles/ (the rendered frame of each variant), sheet.png and results.csv. A log already there for the
same scene content and frame count is not simulated again (--force re-runs); a variant that diverges or fails
is marked in the sheet and the table while the others finish; Ctrl-C stops the sweep, keeps every finished
log and writes the table and sheet of what finished.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from pipeline.errors import EXIT_FAILURE, EXIT_INTERRUPTED, UserError
from pipeline.executors import make_executor
from pipeline.sweep_spec import build_sweep, expand, name_variants, preset_names

DEFAULT_OUT = Path("out/sweeps")


def register(sub, help_line: str) -> None:
    p = sub.add_parser("sweep", help=help_line,
                       description=__doc__.split("\n\n")[0],
                       epilog=f"presets: {', '.join(preset_names()) or '(none)'}")
    p.add_argument("target", metavar="SCENE|PRESET",
                   help="a scene (built-in name or .json) or a preset name from sweeps/ (or a preset .json)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY[,KEY]=V1,V2,...",
                   help="a scene key (cloth.ks) or render.OPTION (render.shader) and its values; repeat for a "
                        "grid of every combination")
    p.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE",
                   help="a fixed scene override for every variant, as for simulate")
    p.add_argument("--frame", type=int, help="the frame shown and measured (default 90, or the preset's)")
    p.add_argument("--frames", type=int, metavar="N", help="frames to simulate (default FRAME + 1)")
    p.add_argument("--shader", help="render shader of the tiles (default normal)")
    p.add_argument("--view", help="camera preset of the tiles: front, top, side, bottom (default front)")
    p.add_argument("--size", metavar="WxH", help="tile size (default 320x240)")
    p.add_argument("--render-arg", action="append", default=[], metavar="OPTION", dest="render_args",
                   help="pass an option to clothsim render for every tile, e.g. --render-arg=--fit")
    p.add_argument("--no-render", action="store_true", help="only simulate and measure: no tiles, no sheet")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default out/sweeps/NAME)")
    p.add_argument("--executor", metavar="local|dask://HOST:PORT", default="local",
                   help="local worker processes (default) or an existing Dask distributed scheduler")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes, one core each (default: one per core)")
    p.add_argument("--store", type=Path, metavar="DIR",
                   help="a folder every worker and this machine see at the same path, where logs are written "
                        "and cached; without it Dask workers send each log back")
    p.add_argument("--force", action="store_true", help="simulate and render again even where cached")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def finished_log(path: Path, frames: int) -> bool:
    """A cached log counts if it reads, and it ran all its frames or diverged (that too is its result)."""
    if not path.is_file():
        return False
    from schemas.log import LogError, open_log
    try:
        log = open_log(path)
    except (LogError, OSError):
        return False
    status = log.run.get("status")
    return (status == "complete" and log.frame_count == frames) or status == "diverged"


def _write_atomic(path: Path, data: bytes) -> None:
    part = path.with_name(path.name + ".part")
    part.write_bytes(data)
    part.replace(path)


class SweepRun:
    """The variants of one sweep, their tasks (one per distinct log) and what came back."""

    def __init__(self, sweep, variants, out: Path, log_dir: Path, render: bool, force: bool):
        self.sweep, self.variants, self.out, self.log_dir = sweep, variants, out, log_dir
        self.tile_dir = out / "tiles"
        self.render, self.force = render, force
        self.simulated = self.cached = 0
        from schemas.scene import resolve_scene, scene_source
        self.source = scene_source(resolve_scene(sweep.scene))  # recorded in each log, as simulate does

    def tile_args(self, v) -> list:
        s = self.sweep
        return ["--shader", s.shader, "--view", s.view, "--size", s.size, *s.render_args, *v.render_args]

    def tasks(self, shares_files: bool, threads: int) -> tuple[list, list]:
        """(tasks to submit with the variants each covers, variants already complete from the cache)."""
        groups = {}
        for v in self.variants:
            if v.error:
                v.result = {"outcome": "failed", "reason": v.error}
            else:
                groups.setdefault(v.log_name, []).append(v)
        tasks, done = [], []
        for log_name, members in groups.items():
            log_path = self.log_dir / log_name
            cached = not self.force and finished_log(log_path, self.sweep.frames)
            renders = {}
            if self.render:
                for v in members:
                    if self.force or not cached or not (self.tile_dir / v.tile_name).exists():
                        renders[v.tile_name] = {"tile": v.tile_name, "frame": self.sweep.frame,
                                                "args": self.tile_args(v)}
            if cached:
                self.cached += 1
                for v in members:
                    v.result["cached"] = True
                if not renders:
                    done += members
                    continue
            task = {"log_name": log_name, "scene": members[0].scene, "source": self.source,
                    "frames": self.sweep.frames, "measure_frame": self.sweep.frame, "simulate": not cached,
                    "renders": list(renders.values()), "threads": threads,
                    "log_path": str(log_path.resolve()) if shares_files else None}
            if cached:
                from schemas.log import open_log
                task["frame_count"] = open_log(log_path).frame_count
                if not shares_files:
                    task["log_bytes"] = log_path.read_bytes()
            tasks.append((task, members))
        return tasks, done

    def accept(self, members, result: dict) -> None:
        """Store what a task sent back and measure its variants from the log."""
        status = result.get("status")
        if status in ("failed", "interrupted"):
            reason = result.get("reason") or ("stopped by Ctrl-C before its last frame" if status == "interrupted"
                                              else "")
            for v in members:
                v.result.update(outcome=status, reason=reason)
            return
        if result.get("simulated"):  # a log written now, not a run that stopped without one
            self.simulated += 1
        log_path = self.log_dir / result["log_name"]
        if result.get("log_bytes") is not None:
            log_path.parent.mkdir(parents=True, exist_ok=True)
            _write_atomic(log_path, result["log_bytes"])
        self.tile_dir.mkdir(parents=True, exist_ok=True)
        for name, data in result.get("tiles", {}).items():
            _write_atomic(self.tile_dir / name, data)
        self.measure(members, result.get("render_errors", {}), result.get("measures"))

    def measure(self, members, render_errors=None, measures=None) -> None:
        """The variants' figures: those the task measured, or read here from the log (cached variants)."""
        from pipeline.sweep_report import measure_or_fail
        for v in members:
            v.result.update(measures if measures is not None else
                            measure_or_fail(self.log_dir / v.log_name, self.sweep.frame))
            v.result.setdefault("cached", False)
            if render_errors and v.tile_name in render_errors:
                v.result["render_error"] = render_errors[v.tile_name]
                v.result["reason"] = (v.result.get("reason", "") + f" render failed: {render_errors[v.tile_name]}"
                                      ).strip()

    def write(self) -> list:
        from pipeline.sweep_report import write_csv, write_sheet
        self.out.mkdir(parents=True, exist_ok=True)
        written = [self.out / "results.csv"]
        write_csv(self.sweep, self.variants, written[0])
        if self.render:
            written.append(self.out / "sheet.png")
            write_sheet(self.sweep, self.variants, self.tile_dir, written[1])
        return written


def execute(state: SweepRun, executor, tasks, quiet: bool):
    """Run the tasks; after Ctrl-C returns the futures it left unfinished (None if it came to no Ctrl-C), for
    after the executor closes."""
    from pipeline.progress import progress
    with progress(total=len(state.variants), desc=f"sweep {state.sweep.name}", unit="variant",
                  disable=quiet) as bar:
        bar.update(len(state.variants) - sum(len(m) for _, m in tasks))
        futures = {executor.submit(task): members for task, members in tasks}
        pending = dict(futures)
        try:
            for future in executor.completed(list(futures)):
                members = pending[future]
                state.accept(members, _result(future))
                del pending[future]  # only now: a Ctrl-C inside accept leaves it for accept_finished
                bar.update(len(members))
        except KeyboardInterrupt:
            executor.interrupt(list(pending))
            return pending
    return None


def _result(future) -> dict:
    try:
        return future.result()
    except Exception as exc:  # the worker itself died or the cluster lost the task
        return {"status": "failed", "reason": f"{exc.__class__.__name__}: {exc}"}


def accept_finished(state: SweepRun, pending: dict) -> None:
    """After Ctrl-C and the executor's close: keep what finished while the sweep was stopping."""
    for future, members in pending.items():
        if future.done() and not future.cancelled():
            result = _result(future)
            if result.get("status") != "failed":
                state.accept(members, result)


def check_look(sweep) -> None:
    """Shader and view names are checked before anything runs, not found wrong in every tile."""
    from render.camera import VIEWS
    from render.renderer import SHADERS
    for option, known, fixed in (("shader", SHADERS, sweep.shader), ("view", VIEWS, sweep.view)):
        names = [fixed] + [v for a in sweep.axes if f"render.{option}" in a.keys for v in a.values]
        unknown = [n for n in names if n not in known]
        if unknown:
            raise UserError(f"--{option}: unknown {option} {unknown[0]!r}; choose from {', '.join(known)}")
    try:
        width, height = (int(v) for v in sweep.size.lower().split("x"))
        assert width > 0 and height > 0
    except (ValueError, AssertionError):
        raise UserError(f"--size: expected WIDTHxHEIGHT such as 320x240, got {sweep.size!r}") from None


def prepare(args) -> SweepRun:
    """The sweep's variants and output folders, from the command line (every bad option is found here)."""
    sweep = build_sweep(args.target, args.vary, args.overrides, frame=args.frame, frames=args.frames,
                        shader=args.shader, view=args.view, size=args.size, render_args=args.render_args)
    if not args.no_render:
        check_look(sweep)
    variants = expand(sweep)
    name_variants(sweep, variants)
    if variants and all(v.error for v in variants):  # a misspelt key, say: nothing would run
        more = f" (and {len(variants) - 1} more variants)" if len(variants) > 1 else ""
        raise UserError(f"every variant is invalid: {variants[0].error}{more}")
    out = args.out or DEFAULT_OUT / sweep.name
    log_dir = args.store or out / "logs"
    try:
        log_dir.mkdir(parents=True, exist_ok=True)
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out}: cannot create: {exc.strerror or exc}", code=EXIT_FAILURE) from None
    return SweepRun(sweep, variants, out, log_dir, render=not args.no_render, force=args.force)


def run(args) -> int:
    started = time.perf_counter()
    # first, so that local workers are ready by the time the tasks are
    executor = make_executor(args.executor, args.workers, shares_store=args.store is not None)
    unfinished = None
    try:
        state = prepare(args)
        threads = getattr(executor, "threads", 1)
        tasks, done = state.tasks(executor.shares_files, threads)
        state.measure(done)
        unfinished = execute(state, executor, tasks, args.quiet)
    finally:
        executor.close()  # local: waits for the running tasks, which stop at their next frame after Ctrl-C
    if unfinished is not None:
        accept_finished(state, unfinished)
    variants, sweep = state.variants, state.sweep
    for v in variants:
        if not v.result.get("outcome"):
            v.result.update(outcome="interrupted", reason="stopped before this variant finished")
    written = state.write()
    outcomes = [v.result["outcome"] for v in variants]
    counts = ", ".join(f"{outcomes.count(k)} {k}" for k in dict.fromkeys(outcomes))
    plural = "s" if len(variants) != 1 else ""
    print(f"sweep {sweep.name}: {len(variants)} variant{plural} ({counts}); {state.simulated} simulated, "
          f"{state.cached} cached, in {time.perf_counter() - started:.1f} s -> {', '.join(map(str, written))}")
    if unfinished is not None:
        print("clothsim sweep: interrupted; finished logs are kept", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_FAILURE if "failed" in outcomes else 0
