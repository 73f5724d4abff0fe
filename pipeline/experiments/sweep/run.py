"""run_sweep: a sweep from its options to logs, tiles, results.csv and sheet.png, on an executor.

Ctrl-C stops the sweep, keeps every finished log and writes the table and sheet of what finished."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from pipeline.errors import EXIT_FAILURE, UserError
from pipeline.experiments.executors import drive, make_executor
from pipeline.experiments.sweep.plan import check_look, name_variants, plan_tasks
from pipeline.experiments.sweep.spec import build_sweep, expand
from pipeline.stages.outputs import write_bytes

DEFAULT_OUT = Path("out/sweeps")
PRELOAD = ["pipeline.experiments.preload"]  # what the workers' fork server imports


@dataclass
class SweepSummary:
    name: str
    variants: list
    simulated: int  # logs written by this run
    cached: int  # logs found already there
    wall: float
    written: list  # results.csv, sheet.png
    interrupted: bool


class SweepRun:
    """The variants of one sweep and what came back for them."""

    def __init__(self, sweep, variants, out: Path, log_dir: Path, render: bool):
        self.sweep, self.variants, self.out, self.log_dir = sweep, variants, out, log_dir
        self.tile_dir = out / "tiles"
        self.render = render
        self.simulated = 0

    def accept(self, members, result: dict) -> None:
        """Store what a task sent back and record its variants' figures."""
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
            write_bytes(log_path, result["log_bytes"])
        self.tile_dir.mkdir(parents=True, exist_ok=True)
        for name, data in result.get("tiles", {}).items():
            write_bytes(self.tile_dir / name, data)
        self.measure(members, result.get("render_errors", {}), result.get("measures"))

    def measure(self, members, render_errors=None, measures=None) -> None:
        """The variants' figures: those the task measured, or read here from the log (cached variants)."""
        from pipeline.experiments.sweep.report import measure_or_fail
        for v in members:
            v.result.update(measures if measures is not None else
                            measure_or_fail(self.log_dir / v.log_name, self.sweep.frame))
            v.result.setdefault("cached", False)
            if render_errors and v.tile_name in render_errors:
                v.result["render_error"] = render_errors[v.tile_name]
                v.result["reason"] = (v.result.get("reason", "") + f" render failed: {render_errors[v.tile_name]}"
                                      ).strip()

    def write(self) -> list:
        from pipeline.experiments.sweep.report import write_csv, write_sheet
        self.out.mkdir(parents=True, exist_ok=True)
        written = [self.out / "results.csv"]
        write_csv(self.sweep, self.variants, written[0])
        if self.render:
            written.append(self.out / "sheet.png")
            write_sheet(self.sweep, self.variants, self.tile_dir, written[1])
        return written


def _result(future) -> dict:
    try:
        return future.result()
    except Exception as exc:  # the worker itself died or the cluster lost the task
        return {"status": "failed", "reason": f"{exc.__class__.__name__}: {exc}"}


def prepare(options) -> tuple:
    """The sweep, its variants and output folders, from the options (every bad option is found here)."""
    sweep = build_sweep(options.target, options.vary, options.overrides, frame=options.frame,
                        frames=options.frames, shader=options.shader, view=options.view, size=options.size,
                        render_args=options.render_args)
    if not options.no_render:
        check_look(sweep)
    variants = expand(sweep)
    name_variants(sweep, variants)
    if variants and all(v.error for v in variants):  # a misspelt key, say: nothing would run
        more = f" (and {len(variants) - 1} more variants)" if len(variants) > 1 else ""
        raise UserError(f"every variant is invalid: {variants[0].error}{more}")
    out = options.out or DEFAULT_OUT / sweep.name
    log_dir = options.store or out / "logs"
    try:
        log_dir.mkdir(parents=True, exist_ok=True)
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out}: cannot create: {exc.strerror or exc}", code=EXIT_FAILURE) from None
    return sweep, variants, out, log_dir


def run_sweep(options) -> SweepSummary:
    """options: those of `clothsim sweep` (target, vary, overrides, frame, frames, shader, view, size,
    render_args, no_render, out, executor, workers, store, force, quiet)."""
    from pipeline.experiments.sweep.task import run_task
    from pipeline.progress import progress
    from schemas.scene import resolve_scene, scene_source

    started = time.perf_counter()
    # first, so that local workers are ready by the time the tasks are
    executor = make_executor(options.executor, options.workers, shares_store=options.store is not None,
                             preload=PRELOAD)
    unfinished = []
    try:
        sweep, variants, out, log_dir = prepare(options)
        state = SweepRun(sweep, variants, out, log_dir, render=not options.no_render)
        source = scene_source(resolve_scene(sweep.scene))  # recorded in each log, as simulate does
        tasks, done, cached = plan_tasks(sweep, variants, source, log_dir, state.tile_dir, state.render,
                                         options.force, executor.shares_files, getattr(executor, "threads", 1))
        state.measure(done)
        members_of = {id(task): members for task, members in tasks}
        with progress(total=len(variants), desc=f"sweep {sweep.name}", unit="variant",
                      disable=options.quiet) as bar:
            bar.update(len(variants) - sum(len(m) for _, m in tasks))

            def accept(task, future):
                state.accept(members_of[id(task)], _result(future))
                bar.update(len(members_of[id(task)]))

            unfinished = drive(executor, run_task, [task for task, _ in tasks], accept)
    finally:
        executor.close()  # local: waits for the running tasks, which stop at their next frame after Ctrl-C
    for task, future in unfinished:  # keep what finished while the sweep was stopping
        if future.done() and not future.cancelled():
            result = _result(future)
            if result.get("status") != "failed":
                state.accept(members_of[id(task)], result)
    for v in variants:
        if not v.result.get("outcome"):
            v.result.update(outcome="interrupted", reason="stopped before this variant finished")
    written = state.write()
    return SweepSummary(sweep.name, variants, state.simulated, cached, time.perf_counter() - started, written,
                        interrupted=bool(unfinished))
