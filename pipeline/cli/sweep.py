"""`clothsim sweep`: simulate every combination of some scene parameters, render one frame of each and put
them side by side, like the write-up's comparison tables.

    clothsim sweep sphere --vary cloth.ks=500,5000,50000 --vary cloth.density=10,150 --frame 90 \\
        --shader normal --view top --out DIR
    clothsim sweep writeup-sphere-ks              # a preset from sweeps/ (format: pipeline/experiments/sweep/spec.py)
    clothsim sweep writeup-sphere-ks --executor dask://HOST:PORT [--store /shared/logs]

DIR gets logs/ (one MCAP log per distinct simulation, named by the hash of its normalised scene plus its
values), tiles/ (the rendered frame of each variant), sheet.png and results.csv. A log already there for the
same scene content and frame count is not simulated again (--force re-runs); a variant that diverges or fails
is marked in the sheet and the table while the others finish; Ctrl-C stops the sweep, keeps every finished
log and writes the table and sheet of what finished.
"""
from __future__ import annotations

import sys
from pathlib import Path

from pipeline.errors import EXIT_FAILURE, EXIT_INTERRUPTED
from pipeline.experiments.sweep.run import run_sweep
from pipeline.experiments.sweep.spec import preset_names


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
    p.add_argument("--view", help="camera preset of the tiles: front, top, side, bottom (default: a preset's own; "
                                  "for a scene, framed on the cloth from 30 degrees above, --fit --camera-phi 60, "
                                  "unless a view or camera option is given)")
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


def run(args) -> int:
    summary = run_sweep(args)
    outcomes = [v.result["outcome"] for v in summary.variants]
    counts = ", ".join(f"{outcomes.count(k)} {k}" for k in dict.fromkeys(outcomes))
    plural = "s" if len(outcomes) != 1 else ""
    print(f"sweep {summary.name}: {len(outcomes)} variant{plural} ({counts}); {summary.simulated} simulated, "
          f"{summary.cached} cached, in {summary.wall:.1f} s -> {', '.join(map(str, summary.written))}")
    if summary.interrupted:
        print("clothsim sweep: interrupted; finished logs are kept", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_FAILURE if "failed" in outcomes else 0
