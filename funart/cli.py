"""The ``funart`` command. Subcommands import their heavy modules lazily so ``--help`` is fast.

Each subcommand is registered with ``_command(name, help)`` as a function taking the parsed
arguments; FunArtError becomes a one-line message and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from pathlib import Path

from funart.errors import FunArtError

log = logging.getLogger(__name__)

_COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]] = {}


def command(name: str, help: str, configure: Callable[[argparse.ArgumentParser], None]):
    """Register a subcommand: ``configure`` adds its arguments, the decorated function runs it."""

    def wrap(fn: Callable[[argparse.Namespace], int]):
        _COMMANDS[name] = (help, configure, fn)
        return fn

    return wrap


def _register_all() -> None:
    # Importing these modules only registers argument parsers; they import heavy libraries
    # inside their run functions.
    from funart import commands  # noqa: F401


def build_parser() -> argparse.ArgumentParser:
    _register_all()
    parser = argparse.ArgumentParser(
        prog="funart",
        description="Articulation-aware functional scene graphs from RGB-D, exported to URDF/MJCF/USD and verified in MuJoCo.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (help_text, configure, fn) in _COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        configure(p)
        p.set_defaults(_run=fn)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "_run", None):
        parser.print_help()
        return 1
    try:
        from funart.manifest import cli_spec, output_context
        from funart.outputs import check_outputs

        spec = cli_spec(parser, sys.argv[1:] if argv is None else argv, args)
        check_outputs(args, spec.command, [r.path for r in spec.inputs])  # before any work
        with output_context(spec):
            return int(args._run(args) or 0)
    except FunArtError as exc:
        print(f"funart {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"funart {args.command}: interrupted", file=sys.stderr)
        return 130


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from exc
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def existing_path(text: str) -> Path:
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{text} does not exist")
    return path


if __name__ == "__main__":
    sys.exit(main())
