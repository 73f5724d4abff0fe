"""`clothsim info LOG.mcap`: print what a log holds (pipeline.stages.info)."""
from __future__ import annotations

import json

from pipeline.stages.info import describe
from pipeline.stages.logs import open_log_for, verify_log


def register(sub, help_line: str) -> None:
    p = sub.add_parser("info", help=help_line,
                       description="Print a log's scene, solver settings, frames, time span, size, and whether "
                                   "it was finalised or recovered from a run that did not finish.")
    p.add_argument("log", help="an MCAP log written by clothsim simulate")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--no-verify", action="store_true", help="trust the index: skip reading every chunk's checksum")
    p.set_defaults(func=run)


def run(args) -> int:
    log = open_log_for("info", args.log, announce_warnings=False)  # info lists them in its report
    if not args.no_verify:
        verify_log(log)
    d = describe(log)
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    solver = d["solver"]
    status = d["run"].get("status", "unknown (run did not finish)")
    reason = d["run"].get("reason")
    print(f"{d['path']}  ({d['size_bytes'] / 1e6:.2f} MB, log schema v{d['schema_version']}, {d['state']})")
    print(f"  scene     {d['source']}: {d['grid'][0]}x{d['grid'][1]} cloth, {d['spheres']} sphere(s), "
          f"{d['planes']} plane(s), {len(d['meshes'])} mesh(es)")
    for mesh in d["meshes"]:
        print(f"  {mesh['name']:<9} {mesh['file']}: {mesh['triangles']} triangles, {mesh['vertices']} vertices, "
              f"{'closed' if mesh['closed'] else 'open'}, friction {mesh['friction']:g}")
    for line in d["moves"]:
        print(f"  moves     {line}")
    print(f"  solver    {solver.get('integrator')}, {solver.get('substeps')} substeps/frame, dt {solver.get('dt', 0):.3g} s, "
          f"self-collision {solver.get('self_collision')}, springs {', '.join(solver.get('enabled_springs', []))}")
    print(f"  frames    {d['frames']} at {d['frames_per_sec']:g} fps, t = 0 .. {d['time_span'][1]:.3f} s")
    print(f"  run       {status}" + (f": {reason}" if reason else ""))
    if d["warm_up_s"] is not None:
        print(f"  kernels   loaded in {d['warm_up_s']:.2f} s before frame 0, kept out of every frame's wall time")
    print("  versions  " + ", ".join(f"{k} {v}" for k, v in d["versions"].items()))
    for w in d["warnings"]:
        print(f"  warning   {w}")
    for side in d["side_logs"]:
        print(f"  beside it {side}: a run replacing this log (--force), still writing or killed before its end; "
              f"`clothsim info` it")
    return 0
