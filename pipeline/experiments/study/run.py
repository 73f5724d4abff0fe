"""run_study and run_ablation: the study's runs on an executor (local workers or Dask), scored, charted and
written to --out; each returns what the command prints."""
from __future__ import annotations

import math
import time

from pipeline.errors import UserError
from pipeline.experiments.executors import drive, make_executor
from pipeline.experiments.study.charts import plot_error_vs_cost, plot_stability, plot_stability_strip
from pipeline.experiments.study.plan import (CASES, COMPARISON, REFERENCE_SUBSTEPS, SUBSTEPS, USER_REFERENCE_SUBSTEPS,
                                             USER_SUBSTEPS, ablation_tasks, grid_overrides, own_setting,
                                             parse_list, study_tasks, user_cases)
from pipeline.experiments.study.report import (read_results, recommendations, summary_markdown, write_ablation,
                                               write_csv)
from pipeline.experiments.study.score import ablation_rows, score
from pipeline.progress import progress
from pipeline.stages.outputs import write_text

PRELOAD = ["pipeline.experiments.preload"]  # what the workers' fork server imports


def _cost_guess(task: dict) -> float:
    factor = {"verlet": 1.0, "xpbd": 2.0, "implicit": 6.0}[task["integrator"]]
    return factor * (task.get("substeps") or 30) * (task.get("grid_guess", 50) ** 2)


def run_tasks(tasks: list, args, desc: str) -> list:
    """Run tasks on the executor args names (args.executor, args.workers), the most expensive first so the
    workers end together."""
    from pipeline.experiments.study.task import run_task
    tasks = sorted(tasks, key=_cost_guess, reverse=True)
    results = []
    executor = make_executor(args.executor, args.workers, shares_store=True, preload=PRELOAD)
    try:
        with progress(total=len(tasks), desc=desc, unit="run", disable=args.quiet) as bar:
            def collect(task, future):
                results.append(future.result())
                bar.update(1)
            if drive(executor, run_task, tasks, collect):
                raise KeyboardInterrupt
    finally:
        executor.close()
    return results


def check_options(args) -> None:
    if args.grid is not None and args.grid < 3:
        raise UserError(f"--grid: at least 3 points a side, got {args.grid}")
    if args.workers < 1:
        raise UserError(f"--workers: must be at least 1, got {args.workers}")


def _cases(args) -> tuple[list, dict]:
    """The cases to study: the user's SCENE arguments, or --cases of the built-in ones."""
    if args.scene_files:
        known = user_cases(args.scene_files)
        return list(known), known
    cases = parse_list(args.cases, str, "--cases")
    for case in cases:
        if case not in CASES:
            raise UserError(f"--cases: unknown case {case!r} (choose from {', '.join(CASES)})")
    return cases, CASES


def reference_substeps(args, cases: list, known: dict, substeps: list) -> int:
    """--reference-substeps, or its default: for the built-in cases REFERENCE_SUBSTEPS; for a user's scenes
    USER_REFERENCE_SUBSTEPS, raised to four times verlet's predicted limit for a stiff scene, and at least
    twice the finest studied count."""
    if args.reference_substeps is not None:
        return args.reference_substeps
    if known is CASES:
        return REFERENCE_SUBSTEPS
    from schemas.scene import load_scene
    from sim import build_model
    from sim.stability import critical_step
    finest = max(USER_REFERENCE_SUBSTEPS, 2 * max(substeps))
    for case in cases:
        scene, overrides = known[case]
        loaded = load_scene(scene, overrides + COMPARISON)[0]
        model = build_model({**loaded, "mesh": []}, 1)  # the springs alone set the critical step
        finest = max(finest, math.ceil(4 / model.frames_per_sec / critical_step(model)))
    return finest


def run_study(args) -> str:
    """The study, as `clothsim study` options say; returns what to print."""
    check_options(args)
    cases, known = _cases(args)
    user = known is not CASES
    from sim.integrators import INTEGRATORS
    integrators = parse_list(args.integrators, str, "--integrators")
    for name in integrators:
        if name not in INTEGRATORS:
            raise UserError(f"--integrators: unknown integrator {name!r} (choose from {', '.join(INTEGRATORS)})")
    if args.substeps is not None:
        substeps = sorted(set(parse_list(args.substeps, int, "--substeps")))
    elif user:  # and each scene's own setting, to see what it costs and how far it is off
        own = [own_setting(studied_scene(known[c], args.grid)) for c in cases]
        substeps = sorted(set(USER_SUBSTEPS) | {s[1] for s in own if s is not None})
    else:
        substeps = list(SUBSTEPS)
    ks_values = sorted(set(parse_list(args.stability_ks, float, "--stability-ks")))
    if min(substeps) < 1 or (args.reference_substeps is not None and args.reference_substeps < 2) \
            or not args.duration > 0:
        raise UserError("--substeps, --reference-substeps, --duration: must be positive")
    args.reference_substeps = reference_substeps(args, cases, known, substeps)
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    stability = not (args.no_stability or user)
    if args.replot:
        try:
            results = read_results(args.out / "results.csv")
        except (OSError, KeyError, ValueError) as exc:
            raise UserError(f"{args.out / 'results.csv'}: cannot read for --replot: {exc}") from None
        asked = cases
        cases = [c for c in cases if any(r["case"] == c and r["section"] == "reference" for r in results)]
        integrators = [i for i in integrators if any(r["integrator"] == i for r in results)]
        if not cases or not integrators:  # e.g. a scene's study replotted without naming the scene again
            held = sorted({r["case"] for r in results if r["section"] == "reference"})
            raise UserError(f"{args.out / 'results.csv'}: no study of {', '.join(asked)} with "
                            f"{args.integrators} to redraw (it holds {', '.join(held) or 'none'}); name the "
                            f"scenes it studied: clothsim study SCENE ... --replot")
        substeps = sorted({r["substeps"] for r in results if r["section"] == "study"})
        runs = [r for r in results if r["section"] == "stability"]
        ks_values = sorted({r["ks"] for r in runs})
        stability = stability and bool(runs)
        if runs:
            args.stability_grid = runs[0]["grid"]
    else:
        tasks = study_tasks(args, cases, integrators, substeps, ks_values, known, stability)
        results = score(run_tasks(tasks, args, "study"))
        write_csv(results, args.out / "results.csv")
    charts = ["error_vs_cost.png"]
    data = {c: studied_scene(known[c], args.grid) for c in cases} if user else {}
    settings = {c: own_setting(data[c]) for c in cases} if user else None
    plot_error_vs_cost(results, cases, integrators, args.out / charts[0], settings)
    if user:
        charts.append("stability_strip.png")
        plot_stability_strip(results, cases, integrators, substeps, args.out / charts[-1], data)
    elif stability:
        charts.append("stability_map.png")
        plot_stability(results, integrators, ks_values, substeps, args.stability_grid, args.out / charts[-1])
    summary = summary_markdown(results, cases)
    write_text(args.out / "summary.md", summary)
    head = recommendations(results, cases, {c: known[c][0] for c in cases}, data) if user else \
        summary.split("\n\n")[0]
    return head + "\n" + f"{args.out}: results.csv, {', '.join(charts)}, summary.md ({len(results)} runs, " + \
        ("redrawn)" if args.replot else f"{time.perf_counter() - started:.0f} s, {args.workers} workers)")


def studied_scene(case: tuple, grid) -> dict:
    """A case's scene as the study runs it: its overrides, the comparison's and --grid's applied."""
    from schemas.scene import load_scene
    scene, overrides = case
    return load_scene(scene, overrides + COMPARISON + grid_overrides(scene, grid))[0]


def run_ablation(args) -> str:
    """What each optional part of each scene costs and changes; returns what to print."""
    check_options(args)
    from schemas.scene import builtin_scene_names
    scenes = list(user_cases(args.scene_files).values()) if args.scene_files else parse_list(args.scenes, str, "--scenes")
    scenes = [s[0] if isinstance(s, tuple) else s for s in scenes]
    for scene in scenes:
        if not args.scene_files and scene not in builtin_scene_names():
            raise UserError(f"--scenes: unknown scene {scene!r} (choose from {', '.join(builtin_scene_names())})")
    if args.repeats < 1:
        raise UserError(f"--repeats: at least 1, got {args.repeats}")
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    results = run_tasks(ablation_tasks(args, scenes), args, "ablation")
    rows = ablation_rows(results, scenes)
    table = write_ablation(rows, args.out / "ablation.csv", args.out / "ablation.md")
    return table + "\n" + \
        f"{args.out}: ablation.csv, ablation.md ({len(results)} runs in {time.perf_counter() - started:.0f} s)"
