"""The ``studio`` command line."""

from __future__ import annotations

import argparse
import sys

from studio import __version__
from studio.cli.limits import limits_from_args
from studio.errors import StudioError
from studio.recordings.limits import current_limits, use_limits

COMMANDS = (
    "info_cmd",
    "import_cmd",
    "calibrate_cmd",
    "demo_cmd",
    "fit_cmd",
    "plot_cmd",
    "classify_cmd",
    "evaluate_cmd",
    "replay_cmd",
    "studio.server.serve_cmd",
    "models_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    import importlib

    parser = argparse.ArgumentParser(
        prog="studio",
        description="Grasp Studio: import data-glove recordings of human grasps, learn "
        "time-clustering Takagi-Sugeno grasp primitives, recognise and replay grasps.",
        epilog="Run 'studio COMMAND --help' for the options of a command.",
    )
    parser.add_argument("--version", action="version", version=f"studio {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(name if "." in name else f"studio.cli.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with use_limits(limits_from_args(args) or current_limits()):
            return int(args.func(args) or 0)
    except StudioError as exc:
        print(f"studio {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
