"""`clothsim study [SCENE ...]`: speed against accuracy of the integrators, and (`--ablation`) what each optional
part of a scene costs.

Study: each case (pinned2; pinned2 with ks = 5e5; sphere; or each SCENE given, a file or a built-in name) runs
with each integrator over a range of substeps for one simulated second. Error is the distance at the end to a
reference solution of the same continuous model (verlet at many substeps, shown converged by halving its step). Provot's limit and self-collision are
off: both act per substep, so they change the model with the step rather than approximate it. A stability map
runs the same over spring stiffness on a coarser grid. Writes results.csv, error_vs_cost.png,
stability_map.png and summary.md into --out. For a SCENE, the stability strip (stability_strip.png: which of its
own runs diverged) replaces the map, and the command prints the cheapest setting under 10 %, 1 % and 0.1 % of
the cloth's size as a ready --set line, or says the scene's reference does not converge (contact with friction)
and by how much it moves when its step is halved. Every run is a task for a pool of worker processes, each
single-threaded, so runs do not fight over the cores and their timings compare (pipeline/experiments/study).
"""
from __future__ import annotations

import os
from pathlib import Path

from pipeline.experiments.study.plan import (ABLATION_SCENES, CASES, REFERENCE_INTEGRATOR, REFERENCE_SUBSTEPS,
                                             STABILITY_GRID, STABILITY_KS, STUDIED, SUBSTEPS, USER_REFERENCE_SUBSTEPS,
                                             USER_SUBSTEPS)
from pipeline.experiments.study.run import run_ablation, run_study


def register(sub, help_line: str) -> None:
    p = sub.add_parser("study", help=help_line,
                       description=__doc__.split("\n\n")[0])
    p.add_argument("scene_files", nargs="*", metavar="SCENE",
                   help="scene files or built-in names to study instead of the built-in cases (--cases)")
    p.add_argument("--ablation", action="store_true",
                   help="instead: what each optional part of each reference scene costs and changes")
    p.add_argument("--out", type=Path, default=Path("out/study"), help="output folder (default out/study/)")
    p.add_argument("--cases", default=",".join(CASES), help=f"comma list of {', '.join(CASES)}")
    p.add_argument("--scenes", default=",".join(ABLATION_SCENES), help="ablation: comma list of scenes")
    p.add_argument("--integrators", default=",".join(STUDIED), help="comma list")
    p.add_argument("--substeps", help=f"comma list of substeps per frame (default {','.join(map(str, SUBSTEPS))}; "
                                      f"for a SCENE {','.join(map(str, USER_SUBSTEPS))})")
    p.add_argument("--grid", type=int, help="points per side for every case (default: the scene's own)")
    p.add_argument("--duration", type=float, default=1.0, help="simulated seconds per run (default 1)")
    p.add_argument("--reference-substeps", type=int,
                   help=f"substeps of the {REFERENCE_INTEGRATOR} reference solution (default {REFERENCE_SUBSTEPS}; "
                        f"for a SCENE {USER_REFERENCE_SUBSTEPS}, or four times verlet's predicted limit if more)")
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


def run(args) -> int:
    print(run_ablation(args) if args.ablation else run_study(args))
    return 0
