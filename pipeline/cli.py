"""`clothsim`: one sub-command per stage. Each stage module adds its parser and a `run(args) -> int`."""
from __future__ import annotations

import argparse
import importlib
import sys

from pipeline.errors import EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_INTERRUPTED, UserError

# sub-command -> module; a module is imported only if present, so stages can land one at a time
COMMANDS = {
    "simulate": "pipeline.simulate",
    "info": "pipeline.info",
    "replay": "pipeline.replay",
    "render": "pipeline.render",
    "study": "pipeline.study",
    "sweep": "pipeline.sweep",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="clothsim",
        description="CS184 ClothSim as a pipeline: simulate a scene to an MCAP log, replay it in rerun, "
                    "re-render it headlessly.")
    parser.add_argument("--version", action="version", version=f"clothsim {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue
            raise
        module.register(sub)
    return parser


def _version() -> str:
    try:
        from importlib.metadata import version
        return version("clothsim")
    except Exception:
        return "unknown"


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"clothsim {args.command}: error: {exc}", file=sys.stderr)
        return exc.code
    except KeyboardInterrupt:
        print(f"clothsim {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
