"""The study's tables: results.csv (and reading it back for --replot), summary.md, and the ablation's CSV
and markdown."""
from __future__ import annotations

import csv
import io
import math
import shlex
from pathlib import Path

from pipeline.experiments.study.plan import COLUMNS
from pipeline.experiments.study.score import converged, reference_change, winners
from pipeline.stages.outputs import write_text


def write_csv(results: list, path: Path) -> None:
    write_text(path, _csv_text(COLUMNS, sorted(results, key=lambda r: (r["section"], r["case"], r["integrator"],
                                                                       r["ks"], r["substeps"])), extrasaction="ignore"))


def _csv_text(fieldnames, rows, **options) -> str:
    out = io.StringIO(newline="")
    writer = csv.DictWriter(out, fieldnames=fieldnames, **options)
    writer.writeheader()
    for r in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items() if k in fieldnames})
    return out.getvalue()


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


def summary_markdown(results: list, cases: list) -> str:
    lines = ["| case | tolerance (max error / size) | cheapest | substeps | CPU s per sim s | max error |",
             "|---|---|---|---|---|---|"]
    for case, tolerance, best, is_resolved in winners(results, cases):
        if best is None:
            lines.append(f"| {case} | {tolerance:g} | {'none' if is_resolved else 'not resolved'} | | | |")
        else:
            lines.append(f"| {case} | {tolerance:g} | {best['integrator']} | {best['substeps']} | "
                         f"{best['cpu_per_sim_second']:.3g} | {best['max_error']:.2g} |")
    lines += ["", "| case | reference | its change when its step is halved (max / size) | converged |",
              "|---|---|---|---|"]
    for case in cases:
        ref = next(r for r in results if r["section"] == "reference" and r["case"] == case)
        change = reference_change(results, case)
        check = "n/a" if change is None else f"{change:.2g}"
        lines.append(f"| {case} | {ref['integrator']} at {ref['substeps']} substeps | {check} | "
                     f"{'yes' if converged(change) else 'no'} |")
    lines += ["", "| case | integrator | substeps | CPU s per sim s | wall s per sim s | max error | rms error | "
              "max strain | energy drift | diverged |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted((r for r in results if r["section"] == "study"),
                    key=lambda r: (cases.index(r["case"]), r["integrator"], r["substeps"])):
        lines.append(f"| {r['case']} | {r['integrator']} | {r['substeps']} | {r['cpu_per_sim_second']:.3g} | "
                     f"{r['wall_per_sim_second']:.3g} | "
                     f"{r['max_error']:.2g} | {r['rms_error']:.2g} | {r['max_strain']:.3g} | "
                     f"{r['energy_drift']:.2g} | {'yes' if r['diverged'] else ''} |")
    return "\n".join(lines) + "\n"


def write_ablation(rows: list, csv_path: Path, markdown_path: Path) -> str:
    """ablation.csv and ablation.md; returns the markdown table."""
    write_text(csv_path, _csv_text(list(rows[0]), rows))
    lines = ["| scene | part | in the scene | CPU s per sim s with / without | time saved | "
             "max vertex change at 1 s (mm) |", "|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['scene']} | {row['part']} | {'yes' if row['in_scene'] else 'no'} | "
                     f"{row['with_part']:.3g} / {row['without_part']:.3g} | {row['time_saved_fraction']:.0%} | "
                     f"{row['max_vertex_change_m'] * 1e3:.3g} |")
    table = "\n".join(lines) + "\n"
    write_text(markdown_path, table)
    return table


def _set_line(scene: str, run: dict) -> str:
    return (f"clothsim simulate {shlex.quote(scene)} --set simulation.integrator={run['integrator']} "
            f"--set simulation.simulation_steps={run['substeps']}")


def _as_good(results: list, case: str, scene: str, spread: float) -> str:
    """For a reference that does not converge: the cheapest run the study cannot tell from it."""
    runs = [r for r in results if r["section"] == "study" and r["case"] == case and not r["diverged"]
            and r["max_error"] <= spread]
    if not runs:
        return "    and no run is within the reference's own spread of it"
    best = min(runs, key=lambda r: r["cpu_per_sim_second"])
    return (f"    the cheapest run the study cannot tell from its reference (error {_percent(best['max_error'])} <= "
            f"{_percent(spread)}): {best['integrator']} at {best['substeps']} substeps, "
            f"{best['cpu_per_sim_second']:.3g} CPU-s per simulated s:  {_set_line(scene, best)}")


def _percent(fraction: float) -> str:
    return f"{fraction * 100:.3g} %"


def recommendations(results: list, cases: list, scenes: dict, data: dict) -> str:
    """What `clothsim study SCENE` prints: per scene, whether its reference converged (and if not, how far it
    moves when its step is halved), and the cheapest setting under each tolerance as a ready --set line.
    scenes: case -> the scene's file or name; data: case -> the scene as studied."""
    lines = []
    for case in cases:
        scene = scenes[case]
        ref = next(r for r in results if r["section"] == "reference" and r["case"] == case)
        change = reference_change(results, case)
        head = f"{case} ({scene}): reference {ref['integrator']} at {ref['substeps']} substeps a frame"
        if ref["diverged"]:
            lines.append(f"{head} diverged at frame {ref['diverged_frame']}: nothing can be scored; try "
                         f"--reference-substeps {2 * ref['substeps']}")
            continue
        if change is None:
            lines.append(f"{head}; its step-halving check did not run or diverged: errors taken on trust")
        elif converged(change):
            lines.append(f"{head}, converged: halving its step moves it by {_percent(change)} of the cloth's size")
        else:
            friction = any(c.get("friction", 0) > 0 for c in data[case]["sphere"] + data[case]["plane"])
            lines.append(f"{head} does NOT converge: halving its step moves it by {_percent(change)} of the "
                         f"cloth's size" + (" (contact with friction acts once per substep)" if friction else "")
                         + f"; errors under about {_percent(2 * change)} are not resolved")
        for _, tolerance, best, is_resolved in winners(results, [case]):
            under = f"  under {_percent(tolerance)} of its size:"
            if not is_resolved:
                lines.append(f"{under} not resolved (the reference itself is off by about {_percent(2 * change)})")
            elif best is None:
                lines.append(f"{under} no run of the study gets there" + (
                    f" with the reference's own {_percent(2 * change)} added" if change and not converged(change)
                    else " (more --substeps?)"))
                if change and not converged(change):
                    lines.append(_as_good(results, case, scene, 2 * change))
            else:
                lines.append(f"{under} {best['integrator']} at {best['substeps']} substeps "
                             f"({best['cpu_per_sim_second']:.3g} CPU-s per simulated s, error "
                             f"{_percent(best['max_error'])}"
                             + (f" + the reference's {_percent(2 * change)}" if change and not converged(change) else "")
                             + f"):  {_set_line(scene, best)}")
    lines.append("(measured with self-collision and the stretch limit off, as the study compares integrators on "
                 "one continuous model: see docs/study.md)")
    return "\n".join(lines) + "\n"
