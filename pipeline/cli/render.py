"""`clothsim render LOG.mcap`: re-shade a log's frames headlessly (pipeline.stages.render)."""
from __future__ import annotations

import sys
from pathlib import Path

from pipeline.stages.logs import open_log_for
from pipeline.stages.render import render_log
from pipeline.stages.render_options import add_render_arguments
from pipeline.stages.render_settings import check_options, resolve_outputs, resolve_settings


def register(sub, help_line: str) -> None:
    p = sub.add_parser(
        "render", help=help_line,
        description="Render logged cloth frames offscreen with the reference's GLSL shaders (Mesa llvmpipe "
                    "through EGL when there is no GPU). The solver never runs: change a shader, re-render.")
    p.add_argument("log", type=Path, help="an MCAP log written by `clothsim simulate`")
    add_render_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    check_options(args)
    log = open_log_for("render", args.log)
    settings = resolve_settings(args, log)
    outputs = resolve_outputs(args, log, settings)
    report = render_log(log, settings, outputs, quiet=args.quiet)

    rendered, shaders = report.rendered, settings.shaders
    if report.unreadable is not None:
        print(f"clothsim render: warning: {args.log}: {report.unreadable}; "
              f"rendered the {len(rendered)} readable frames before it", file=sys.stderr)
    written = []
    if outputs.frame_dirs and rendered:
        names = f"frame_{rendered[0]:05d}.png" if len(rendered) == 1 else \
            f"frame_{rendered[0]:05d}..{rendered[-1]:05d}.png ({len(rendered)} files)"
        written.append(f"{outputs.root}/" + (f"{{{','.join(shaders)}}}/" if len(shaders) > 1 else "") + names)
    written += report.written
    images = len(rendered) * len(shaders)
    rate = images / report.wall if report.wall else 0
    print(f"rendered {len(rendered)} frames x {len(shaders)} shader{'s' if len(shaders) > 1 else ''} at "
          f"{settings.width}x{settings.height} (msaa {report.msaa}) in {report.wall:.1f} s ({rate:.1f} images/s)"
          f" -> {', '.join(written) if written else 'nothing written (--no-png)'}")
    return 0
