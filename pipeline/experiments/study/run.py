"""run_study and run_ablation: the study's runs on an executor (local workers or Dask), scored, charted and
written to --out; each returns what the command prints."""
from __future__ import annotations

import time

from pipeline.errors import UserError
from pipeline.experiments.executors import drive, make_executor
from pipeline.experiments.study.charts import plot_error_vs_cost, plot_stability
from pipeline.experiments.study.plan import CASES, ablation_tasks, parse_list, study_tasks
from pipeline.experiments.study.report import read_results, summary_markdown, write_ablation, write_csv
from pipeline.experiments.study.score import ablation_rows, score
from pipeline.progress import progress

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


def run_study(args) -> str:
    """The study, as `clothsim study` options say; returns what to print."""
    check_options(args)
    cases = parse_list(args.cases, str, "--cases")
    for case in cases:
        if case not in CASES:
            raise UserError(f"--cases: unknown case {case!r} (choose from {', '.join(CASES)})")
    from sim.integrators import INTEGRATORS
    integrators = parse_list(args.integrators, str, "--integrators")
    for name in integrators:
        if name not in INTEGRATORS:
            raise UserError(f"--integrators: unknown integrator {name!r} (choose from {', '.join(INTEGRATORS)})")
    substeps = sorted(set(parse_list(args.substeps, int, "--substeps")))
    ks_values = sorted(set(parse_list(args.stability_ks, float, "--stability-ks")))
    if min(substeps) < 1 or args.reference_substeps < 2 or not args.duration > 0:
        raise UserError("--substeps, --reference-substeps, --duration: must be positive")
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    if args.replot:
        try:
            results = read_results(args.out / "results.csv")
        except (OSError, KeyError, ValueError) as exc:
            raise UserError(f"{args.out / 'results.csv'}: cannot read for --replot: {exc}") from None
        cases = [c for c in cases if any(r["case"] == c and r["section"] == "reference" for r in results)]
        integrators = [i for i in integrators if any(r["integrator"] == i for r in results)]
        substeps = sorted({r["substeps"] for r in results if r["section"] == "study"})
        stability = [r for r in results if r["section"] == "stability"]
        ks_values = sorted({r["ks"] for r in stability})
        args.no_stability = not stability
        if stability:
            args.stability_grid = stability[0]["grid"]
    else:
        results = score(run_tasks(study_tasks(args, cases, integrators, substeps, ks_values), args, "study"))
        write_csv(results, args.out / "results.csv")
    plot_error_vs_cost(results, cases, integrators, args.out / "error_vs_cost.png")
    if not args.no_stability:
        plot_stability(results, integrators, ks_values, substeps, args.stability_grid, args.out / "stability_map.png")
    summary = summary_markdown(results, cases)
    (args.out / "summary.md").write_text(summary)
    return summary.split("\n\n")[0] + "\n" + \
        (f"{args.out}: results.csv, error_vs_cost.png{', stability_map.png' if not args.no_stability else ''}, "
         f"summary.md ({len(results)} runs, " + ("redrawn)" if args.replot else
                                                f"{time.perf_counter() - started:.0f} s, {args.workers} workers)"))


def run_ablation(args) -> str:
    """What each optional part of each scene costs and changes; returns what to print."""
    check_options(args)
    from schemas.scene import builtin_scene_names
    scenes = parse_list(args.scenes, str, "--scenes")
    for scene in scenes:
        if scene not in builtin_scene_names():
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
