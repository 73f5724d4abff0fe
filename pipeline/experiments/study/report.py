"""The study's tables: results.csv (and reading it back for --replot), summary.md, and the ablation's CSV
and markdown."""
from __future__ import annotations

import csv
import math
from pathlib import Path

from pipeline.experiments.study.plan import COLUMNS
from pipeline.experiments.study.score import reference_change, winners


def write_csv(results: list, path: Path) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for r in sorted(results, key=lambda r: (r["section"], r["case"], r["integrator"], r["ks"], r["substeps"])):
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items() if k in COLUMNS})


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
        change = reference_change(results, case)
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


def write_ablation(rows: list, csv_path: Path, markdown_path: Path) -> str:
    """ablation.csv and ablation.md; returns the markdown table."""
    with csv_path.open("w", newline="") as f:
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
    markdown_path.write_text(table)
    return table
