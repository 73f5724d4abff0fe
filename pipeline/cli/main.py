"""`clothsim`: one sub-command per module of pipeline/cli, each with `register(sub, help_line)` and `run(args) -> int`.

Only the chosen command's module is imported: the stages pull in numba, rerun or moderngl, and a command
should not wait for the libraries of the others (importing every stage cost 0.5 s before any work)."""
from __future__ import annotations

import argparse
import importlib
import sys

from pipeline.errors import EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_INTERRUPTED, UserError

# sub-command -> (module, one line for `clothsim --help`)
COMMANDS = {
    "simulate": ("pipeline.cli.simulate", "run a scene and write its frames to an MCAP log"),
    "info": ("pipeline.cli.info", "print what a log holds"),
    "compare": ("pipeline.cli.compare", "compare two logs frame by frame: exit 0 within a tolerance, 1 beyond it"),
    "replay": ("pipeline.cli.replay", "put a log on rerun's timeline (.rrd file or a live viewer)"),
    "render": ("pipeline.cli.render", "re-shade a log's frames headlessly: PNGs, a video, a contact sheet"),
    "study": ("pipeline.cli.study", "measure the integrators' error against cost and where they go unstable"),
    "sweep": ("pipeline.cli.sweep", "simulate parameter combinations and compare them on one sheet"),
    "export": ("pipeline.cli.export", "write a log's cloth as USD, OBJ, PLY or a Foxglove MCAP for other tools"),
}


def chosen_command(argv) -> str | None:
    """The sub-command argv names: its first word that is not an option (the top level has only flags)."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def build_parser(argv=()) -> argparse.ArgumentParser:
    """The full parser of the command argv chooses; the others are listed by name and help line only."""
    parser = argparse.ArgumentParser(
        prog="clothsim",
        description="CS184 ClothSim as a pipeline: simulate a scene to an MCAP log, replay it in rerun, "
                    "re-render it headlessly.")
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = chosen_command(argv)
    for name, (module_name, help_line) in COMMANDS.items():
        if name == chosen:
            importlib.import_module(module_name).register(sub, help_line)
        else:
            sub.add_parser(name, help=help_line, add_help=False)
    return parser


class _VersionAction(argparse.Action):
    """--version, whose number is looked up only when asked for (importlib.metadata costs every command 25 ms)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="show the program's version number and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from pipeline.version import clothsim_version
        print(f"clothsim {clothsim_version()}")
        parser.exit()


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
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
