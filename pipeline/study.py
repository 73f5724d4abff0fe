"""`clothsim study`: speed against accuracy of the integrators, and (`--ablation`) what each optional part of
a scene costs.

Study: each case (pinned2; pinned2 with ks = 5e5; sphere) runs with each integrator over a range of substeps
for one simulated second. Error is the distance at the end to a reference solution of the same continuous
model (verlet at many substeps, shown converged by halving its step). Provot's limit and self-collision are
off: both act per substep, so they change the model with the step rather than approximate it. A stability map
runs the same over spring stiffness on a coarser grid. Writes results.csv, error_vs_cost.png,
stability_map.png and summary.md into --out. Every run is a task for a pool of spawned worker processes,
each single-threaded, so runs do not fight over the cores and their timings compare.
"""
from __future__ import annotations

import csv
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from pipeline.errors import UserError
from pipeline.executors import make_executor
from pipeline.progress import progress

CASES = {  # name -> (built-in scene, overrides)
    "pinned2": ("pinned2", []),
    "pinned2-stiff": ("pinned2", ["cloth.ks=500000"]),
    "sphere": ("sphere", []),
}
STUDIED = ("verlet", "xpbd", "implicit")
SUBSTEPS = (1, 2, 4, 8, 16, 30, 64, 128, 200)
REFERENCE_INTEGRATOR, REFERENCE_SUBSTEPS = "verlet", 400
COMPARISON = ["simulation.self_collision=false"]  # and stretch_limit=False in the integrator
STABILITY_KS = (500.0, 5000.0, 50000.0, 500000.0, 5000000.0)
STABILITY_GRID = 16
SCENE_SETTING = (30, 5000.0)  # the reference's substeps and ks, marked on both charts
TOLERANCES = (0.1, 0.01, 0.001)  # of the cloth's width, for "who wins where"
ABLATION_SCENES = ("pinned2", "pinned4", "sphere", "plane", "selfCollision")
ABLATION_PARTS = ("self-collision", "bending springs", "Provot constraint", "collision objects")
COLUMNS = ["section", "case", "integrator", "substeps", "dt", "ks", "grid", "cpu_per_sim_second",
           "wall_per_sim_second", "rms_error", "max_error", "max_strain", "energy_drift", "diverged",
           "diverged_frame", "reason"]


def register(sub, help_line: str) -> None:
    p = sub.add_parser("study", help=help_line,
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--ablation", action="store_true",
                   help="instead: what each optional part of each reference scene costs and changes")
    p.add_argument("--out", type=Path, default=Path("study"), help="output folder (default study/)")
    p.add_argument("--cases", default=",".join(CASES), help=f"comma list of {', '.join(CASES)}")
    p.add_argument("--scenes", default=",".join(ABLATION_SCENES), help="ablation: comma list of scenes")
    p.add_argument("--integrators", default=",".join(STUDIED), help="comma list")
    p.add_argument("--substeps", default=",".join(map(str, SUBSTEPS)), help="comma list of substeps per frame")
    p.add_argument("--grid", type=int, help="points per side for every case (default: the scene's own)")
    p.add_argument("--duration", type=float, default=1.0, help="simulated seconds per run (default 1)")
    p.add_argument("--reference-substeps", type=int, default=REFERENCE_SUBSTEPS,
                   help=f"substeps of the {REFERENCE_INTEGRATOR} reference solution (default {REFERENCE_SUBSTEPS})")
    p.add_argument("--stability-grid", type=int, default=STABILITY_GRID,
                   help=f"points per side of the stability map's cloth (default {STABILITY_GRID})")
    p.add_argument("--stability-ks", default=",".join(f"{k:g}" for k in STABILITY_KS), help="comma list of ks")
    p.add_argument("--no-stability", action="store_true", help="skip the stability map")
    p.add_argument("--replot", action="store_true", help="redraw the charts from an existing --out/results.csv")
    p.add_argument("--repeats", type=int, default=2, help="ablation: runs per setting, the cheapest counts")
    p.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1),
                   help="local worker processes, one core each (default: one per core)")
    p.add_argument("--executor", metavar="local|dask://HOST:PORT", default="local",
                   help="local worker processes (default) or an existing Dask distributed scheduler, as for sweep")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


# --- inside a worker ----------------------------------------------------------------------------------------

def run_task(task: dict) -> dict:
    """One simulation run; returns its measurements and final positions (never raises on divergence)."""
    import numba
    numba.set_num_threads(1)  # this thread's solves on one core: its CPU time is then the run's cost
    from schemas.scene import load_scene
    from sim import SimulationDiverged, Simulator, build_model
    from sim.energy import total_energy

    scene, _ = load_scene(task["scene"], task["overrides"])
    if task.get("drop_objects"):
        scene["sphere"], scene["plane"] = [], []
    model = build_model(scene, task.get("substeps"))
    options = {"stretch_limit": task.get("stretch_limit", True)}
    warm = Simulator(model, task["integrator"], **options)  # compile / load the kernels outside the clock
    warm.advance(2) if hasattr(warm, "advance") else warm.substep()
    simulator = Simulator(model, task["integrator"], **options)
    frames = int(round(task["duration"] * model.frames_per_sec)) + 1
    result = {**task, "substeps": model.substeps, "dt": model.dt, "ks": float(scene["cloth"]["ks"]),
              "grid": model.num_width_points, "diverged": False, "diverged_frame": "", "reason": "",
              "max_strain": 0.0, "width": model.width,
              "weight_scale": model.mass * model.num_masses * float(np.linalg.norm(model.gravity)) * model.width}
    start, start_cpu = time.perf_counter(), time.thread_time()
    try:
        for frame in simulator.frames(frames):
            result["max_strain"] = max(result["max_strain"], frame.stats["max_strain"])
        result["positions"] = simulator.state.positions.copy()
        result["energy"] = total_energy(model, simulator.state)
    except SimulationDiverged as exc:
        result.update(diverged=True, diverged_frame=exc.frame, reason=exc.reason, positions=None,
                      energy=math.nan, max_strain=math.nan)
    # the CPU time of this thread is the cost: on a shared machine, wall time measures the load
    result["cpu_per_sim_second"] = (time.thread_time() - start_cpu) / task["duration"]
    result["wall_per_sim_second"] = (time.perf_counter() - start) / task["duration"]
    return result


# --- in the main process ------------------------------------------------------------------------------------

def _cost_guess(task: dict) -> float:
    factor = {"verlet": 1.0, "xpbd": 2.0, "implicit": 6.0}[task["integrator"]]
    return factor * (task.get("substeps") or 30) * (task.get("grid_guess", 50) ** 2)


def run_tasks(tasks: list, args, desc: str) -> list:
    """Run tasks on the sweep's executor (args.executor, args.workers), the most expensive first so the
    workers end together."""
    tasks = sorted(tasks, key=_cost_guess, reverse=True)
    results = []
    executor = make_executor(args.executor, args.workers, shares_store=True)
    try:
        with progress(total=len(tasks), desc=desc, unit="run", disable=args.quiet) as bar:
            futures = [executor.submit(t, run=run_task) for t in tasks]
            try:
                for future in executor.completed(futures):
                    results.append(future.result())
                    bar.update(1)
            except BaseException:
                executor.interrupt(futures)
                raise
    finally:
        executor.close()
    return results


def _parse_list(text: str, kind, option: str) -> list:
    try:
        values = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{option}: expected a comma list, got {text!r}") from None
    if not values:
        raise UserError(f"{option}: empty list")
    return values


def _grid_overrides(points) -> list:
    if points is None:
        return []
    return [f"cloth.num_width_points={points}", f"cloth.num_height_points={points}"]


def _pinned_override(scene_name: str, points) -> list:
    """pinned2 pins the top corners by grid index, so a different grid needs them moved."""
    if points is None or not scene_name.startswith("pinned"):
        return []
    last = points - 1
    corners = [[0, 0], [last, 0]] if scene_name == "pinned2" else [[0, 0], [0, last], [last, 0], [last, last]]
    return [f"cloth.pinned={corners}".replace(" ", "")]


def study_tasks(args, cases, integrators, substeps, ks_values) -> list:
    tasks = []
    grid = _grid_overrides(args.grid)
    for case in cases:
        scene, overrides = CASES[case]
        base = {"section": "study", "case": case, "scene": scene, "duration": args.duration,
                "stretch_limit": False, "grid_guess": args.grid or 50,
                "overrides": overrides + COMPARISON + grid + _pinned_override(scene, args.grid)}
        finest = args.reference_substeps
        tasks.append({**base, "section": "reference", "integrator": REFERENCE_INTEGRATOR, "substeps": finest})
        if not (REFERENCE_INTEGRATOR in integrators and finest // 2 in substeps):
            tasks.append({**base, "section": "reference-check", "integrator": REFERENCE_INTEGRATOR,
                          "substeps": finest // 2})
        for integrator in integrators:
            for n in substeps:
                tasks.append({**base, "integrator": integrator, "substeps": n})
    if not args.no_stability:
        points = args.stability_grid
        for integrator in integrators:
            for ks in ks_values:
                for n in substeps:
                    tasks.append({"section": "stability", "case": "pinned2", "scene": "pinned2",
                                  "integrator": integrator, "substeps": n, "duration": args.duration,
                                  "stretch_limit": False, "grid_guess": points,
                                  "overrides": COMPARISON + _grid_overrides(points) + _pinned_override("pinned2", points)
                                  + [f"cloth.ks={ks:g}"]})
    return tasks


def score(results: list) -> list:
    """Errors against each case's reference solution; energy drift in units of the cloth's weight x width."""
    references = {r["case"]: r for r in results if r["section"] == "reference"}
    for r in results:
        r["rms_error"] = r["max_error"] = r["energy_drift"] = math.nan
        ref = references.get(r["case"]) if r["section"] != "stability" else None
        if ref is None or r["diverged"] or ref["diverged"]:
            continue
        distance = np.linalg.norm(r["positions"] - ref["positions"], axis=1)
        r["rms_error"] = float(np.sqrt((distance ** 2).mean())) / r["width"]
        r["max_error"] = float(distance.max()) / r["width"]
        r["energy_drift"] = (r["energy"] - ref["energy"]) / r["weight_scale"]
    return results


def pareto_front(points: list) -> list:
    """(cost, error, ...) tuples none of which another beats on both: sorted by cost, error falling."""
    front, best = [], math.inf
    for p in sorted(points, key=lambda p: (p[0], p[1])):
        if p[1] < best:
            front.append(p)
            best = p[1]
    return front


def winners(results: list, cases: list) -> list:
    """Per case and tolerance: the cheapest run whose max error is under it."""
    rows = []
    for case in cases:
        runs = [r for r in results if r["section"] == "study" and r["case"] == case and not r["diverged"]]
        for tolerance in TOLERANCES:
            ok = [r for r in runs if r["max_error"] <= tolerance]
            best = min(ok, key=lambda r: r["cpu_per_sim_second"]) if ok else None
            rows.append((case, tolerance, best))
    return rows


def write_csv(results: list, path: Path) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for r in sorted(results, key=lambda r: (r["section"], r["case"], r["integrator"], r["ks"], r["substeps"])):
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items() if k in COLUMNS})


def _critical_substeps(ks_values, points) -> list:
    """Predicted fewest stable verlet substeps per frame on the stability map's cloth, per ks."""
    from schemas.scene import load_scene
    from sim import build_model
    from sim.stability import critical_step
    out = []
    for ks in ks_values:
        scene, _ = load_scene("pinned2", COMPARISON + _grid_overrides(points) + _pinned_override("pinned2", points)
                              + [f"cloth.ks={ks:g}"])
        model = build_model(scene, 1)
        out.append(1.0 / model.frames_per_sec / critical_step(model))
    return out


COLOURS = {"verlet": "tab:blue", "xpbd": "tab:orange", "implicit": "tab:green"}


def _reference_change(results: list, case: str):
    """How much the reference moves when its step is halved: errors below this are not resolved."""
    ref = next((r for r in results if r["section"] == "reference" and r["case"] == case), None)
    if ref is None:
        return None
    half = [r for r in results if r["case"] == case and r["integrator"] == ref["integrator"]
            and r["substeps"] == ref["substeps"] // 2 and r["section"] in ("study", "reference-check")]
    return half[0]["max_error"] if half and not half[0]["diverged"] else None


def read_results(path: Path) -> list:
    """results.csv back into the dicts the charts take (for --replot)."""
    numbers = {"substeps", "dt", "ks", "grid", "cpu_per_sim_second", "wall_per_sim_second", "rms_error",
               "max_error", "max_strain", "energy_drift"}
    rows = []
    with path.open() as f:
        for row in csv.DictReader(f):
            for key in numbers:
                row[key] = float(row[key]) if row[key] not in ("", None) else math.nan
            row["substeps"], row["grid"] = int(row["substeps"]), int(row["grid"])
            row["diverged"] = row["diverged"] == "True"
            rows.append(row)
    return rows


def plot_error_vs_cost(results: list, cases: list, integrators: list, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.ticker
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(cases), figsize=(5.2 * len(cases), 4.6), squeeze=False)
    for ax, case in zip(axes[0], cases):
        runs = [r for r in results if r["section"] == "study" and r["case"] == case]
        good = [r for r in runs if not r["diverged"] and r["max_error"] > 0]
        for integrator in integrators:
            mine = sorted((r for r in good if r["integrator"] == integrator), key=lambda r: r["substeps"])
            if not mine:
                continue
            ax.plot([r["cpu_per_sim_second"] for r in mine], [r["max_error"] for r in mine], "o-", ms=4,
                    color=COLOURS.get(integrator), label=integrator)
            for r in mine:
                ax.annotate(str(r["substeps"]), (r["cpu_per_sim_second"], r["max_error"]), fontsize=6,
                            xytext=(3, 3), textcoords="offset points", color=COLOURS.get(integrator))
        front = pareto_front([(r["cpu_per_sim_second"], r["max_error"]) for r in good])
        if front:
            ax.step([p[0] for p in front], [p[1] for p in front], where="post", color="k", lw=1, ls="--",
                    label="Pareto front")
            ax.plot([p[0] for p in front], [p[1] for p in front], "o", mfc="none", mec="k", ms=9)
        setting = [r for r in good if r["integrator"] == "verlet" and r["substeps"] == SCENE_SETTING[0]]
        for r in setting:
            ax.plot(r["cpu_per_sim_second"], r["max_error"], "*", color="red", ms=14, zorder=5,
                    label="reference setting (verlet, 30)")
        floor = _reference_change(results, case)
        if floor is not None and floor > 0:
            ax.axhline(floor, color="grey", lw=1, ls=":", label="reference's own change at half its step")
        diverged = sorted({(r["integrator"], r["substeps"]) for r in runs if r["diverged"]})
        if diverged:
            text = "diverged: " + ", ".join(f"{i}@{n}" for i, n in diverged)
            ax.text(0.02, 0.02, text, transform=ax.transAxes, fontsize=7, color="firebrick", wrap=True)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_title(case)
        ax.set_xlabel("CPU seconds (one core) per simulated second")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("max vertex error at t = 1 s / cloth width")
    axes[0][0].legend(fontsize=8, loc="upper right")
    fig.suptitle("Error against cost (numbers: substeps per frame)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_stability(results: list, integrators: list, ks_values: list, substeps: list, points: int,
                   path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.ticker
    import matplotlib.pyplot as plt

    predicted = _critical_substeps(ks_values, points)
    fig, axes = plt.subplots(1, len(integrators), figsize=(4.6 * len(integrators), 4.2), squeeze=False,
                             sharey=True)
    for ax, integrator in zip(axes[0], integrators):
        runs = [r for r in results if r["section"] == "stability" and r["integrator"] == integrator]
        ok = [r for r in runs if not r["diverged"]]
        bad = [r for r in runs if r["diverged"]]
        ax.plot([r["substeps"] for r in ok], [r["ks"] for r in ok], "o", color="tab:green", label="stable")
        ax.plot([r["substeps"] for r in bad], [r["ks"] for r in bad], "x", color="tab:red", ms=8, mew=2,
                label="diverged")
        ax.plot(predicted, ks_values, "--", color="k", lw=1, label="predicted explicit limit")
        ax.plot(*SCENE_SETTING, "*", color="gold", mec="k", ms=15, label="reference setting", zorder=5)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(min(substeps) / 1.5, max(substeps) * 1.5)
        ax.set_xticks(substeps)
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.tick_params(axis="x", labelsize=7)
        ax.set_title(integrator)
        ax.set_xlabel("substeps per frame (90 frames/s)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("ks (N/m)")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8)
    fig.suptitle(f"Stability: pinned2 on a {points}x{points} grid, 1 s, no stretch limit")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def summary_markdown(results: list, cases: list) -> str:
    lines = ["| case | tolerance (max error / width) | cheapest | substeps | CPU s per sim s | max error |",
             "|---|---|---|---|---|---|"]
    for case, tolerance, best in winners(results, cases):
        if best is None:
            lines.append(f"| {case} | {tolerance:g} | none | | | |")
        else:
            lines.append(f"| {case} | {tolerance:g} | {best['integrator']} | {best['substeps']} | "
                         f"{best['cpu_per_sim_second']:.3g} | {best['max_error']:.2g} |")
    lines += ["", "| case | reference | its change when its step is halved (max / width) |", "|---|---|---|"]
    for case in cases:
        ref = next(r for r in results if r["section"] == "reference" and r["case"] == case)
        change = _reference_change(results, case)
        check = "n/a" if change is None else f"{change:.2g}"
        lines.append(f"| {case} | {ref['integrator']} at {ref['substeps']} substeps | {check} |")
    lines += ["", "| case | integrator | substeps | CPU s per sim s | wall s per sim s | max error | rms error | "
              "max strain | energy drift | diverged |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted((r for r in results if r["section"] == "study"),
                    key=lambda r: (cases.index(r["case"]), r["integrator"], r["substeps"])):
        lines.append(f"| {r['case']} | {r['integrator']} | {r['substeps']} | {r['cpu_per_sim_second']:.3g} | "
                     f"{r['wall_per_sim_second']:.3g} | "
                     f"{r['max_error']:.2g} | {r['rms_error']:.2g} | {r['max_strain']:.3g} | "
                     f"{r['energy_drift']:.2g} | {'yes' if r['diverged'] else ''} |")
    return "\n".join(lines) + "\n"


def run_study(args) -> int:
    cases = _parse_list(args.cases, str, "--cases")
    for case in cases:
        if case not in CASES:
            raise UserError(f"--cases: unknown case {case!r} (choose from {', '.join(CASES)})")
    from sim.integrators import INTEGRATORS
    integrators = _parse_list(args.integrators, str, "--integrators")
    for name in integrators:
        if name not in INTEGRATORS:
            raise UserError(f"--integrators: unknown integrator {name!r} (choose from {', '.join(INTEGRATORS)})")
    substeps = sorted(set(_parse_list(args.substeps, int, "--substeps")))
    ks_values = sorted(set(_parse_list(args.stability_ks, float, "--stability-ks")))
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
    print(summary.split("\n\n")[0])
    print(f"{args.out}: results.csv, error_vs_cost.png{', stability_map.png' if not args.no_stability else ''}, "
          f"summary.md ({len(results)} runs, " + ("redrawn)" if args.replot else
                                                 f"{time.perf_counter() - started:.0f} s, {args.workers} workers)"))
    return 0


# --- ablation ------------------------------------------------------------------------------------------------

def ablation_tasks(args, scenes) -> list:
    tasks = []
    for scene in scenes:
        base = {"section": "ablation", "case": scene, "scene": scene, "integrator": "verlet",
                "duration": args.duration, "grid_guess": args.grid or 50,
                "overrides": _grid_overrides(args.grid) + _pinned_override(scene, args.grid)}
        variants = [{"part": "none"},
                    {"part": "self-collision", "overrides": base["overrides"] + ["simulation.self_collision=false"]},
                    {"part": "bending springs", "overrides": base["overrides"] + ["cloth.enable_bending=false"]},
                    {"part": "Provot constraint", "stretch_limit": False},
                    {"part": "collision objects", "drop_objects": True}]
        for variant in variants:
            for repeat in range(args.repeats):
                tasks.append({**base, **variant, "repeat": repeat})
    return tasks


def _has_part(scene_name: str, part: str) -> bool:
    from schemas.scene import load_scene
    scene, _ = load_scene(scene_name)
    return {"self-collision": scene["simulation"]["self_collision"] not in (False, "off"),
            "bending springs": bool(scene["cloth"]["enable_bending"]), "Provot constraint": True,
            "collision objects": bool(scene["sphere"] or scene["plane"])}[part]


def ablation_rows(results: list, scenes: list) -> list:
    """Per scene and part: the best-of-repeats CPU cost with and without it, and how far the cloth ends up
    from where the full scene puts it."""
    rows = []
    for scene in scenes:
        def best(part):
            runs = [r for r in results if r["case"] == scene and r["part"] == part]
            return min(runs, key=lambda r: r["cpu_per_sim_second"])
        full = best("none")
        for part in ABLATION_PARTS:
            off = best(part)
            if full["diverged"] or off["diverged"]:
                change = math.nan
            else:
                change = float(np.linalg.norm(full["positions"] - off["positions"], axis=1).max())
            rows.append({"scene": scene, "part": part, "in_scene": _has_part(scene, part),
                         "with_part": full["cpu_per_sim_second"], "without_part": off["cpu_per_sim_second"],
                         "time_saved_fraction": 1.0 - off["cpu_per_sim_second"] / full["cpu_per_sim_second"],
                         "max_vertex_change_m": change})
    return rows


def run_ablation(args) -> int:
    from schemas.scene import builtin_scene_names
    scenes = _parse_list(args.scenes, str, "--scenes")
    for scene in scenes:
        if scene not in builtin_scene_names():
            raise UserError(f"--scenes: unknown scene {scene!r} (choose from {', '.join(builtin_scene_names())})")
    if args.repeats < 1:
        raise UserError(f"--repeats: at least 1, got {args.repeats}")
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    results = run_tasks(ablation_tasks(args, scenes), args, "ablation")
    rows = ablation_rows(results, scenes)
    with (args.out / "ablation.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    lines = ["| scene | part | in the scene | CPU s per sim s with / without | time saved | "
             "max vertex change at 1 s (mm) |", "|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['scene']} | {row['part']} | {'yes' if row['in_scene'] else 'no'} | "
                     f"{row['with_part']:.3g} / {row['without_part']:.3g} | {row['time_saved_fraction']:.0%} | "
                     f"{row['max_vertex_change_m'] * 1e3:.3g} |")
    table = "\n".join(lines) + "\n"
    (args.out / "ablation.md").write_text(table)
    print(table)
    print(f"{args.out}: ablation.csv, ablation.md ({len(results)} runs in {time.perf_counter() - started:.0f} s)")
    return 0


def run(args) -> int:
    if args.grid is not None and args.grid < 3:
        raise UserError(f"--grid: at least 3 points a side, got {args.grid}")
    if args.workers < 1:
        raise UserError(f"--workers: must be at least 1, got {args.workers}")
    return run_ablation(args) if args.ablation else run_study(args)


if __name__ == "__main__":
    from pipeline.cli import main
    sys.exit(main(["study", *sys.argv[1:]]))
