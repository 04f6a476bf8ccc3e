"""The ``funart`` command. Subcommands import their heavy modules lazily so ``--help`` is fast.

Each subcommand is registered with ``command(name, help, configure)`` as a function taking the
parsed arguments; FunArtError becomes a one-line message and exit code 2, never a traceback (as
does a bad option: ``_Parser``). Output options (``funart.outputs``) are checked before the
command starts. Exit codes: ``funart.exit_codes``.
"""

from __future__ import annotations

import argparse
import logging
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path

from funart import exit_codes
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


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error (exit code 2), like every other FunArt error."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def parse_known_args(self, args=None, namespace=None):
        from funart.cli_options import resolve_config_defaults

        args = _join_signed_axes(sys.argv[1:] if args is None else list(args))
        namespace, extras = super().parse_known_args(args, namespace)
        return resolve_config_defaults(namespace), extras


# Options whose value may be a negative axis ("--up -y"): argparse takes "-y" for an option and
# fails with "expected one argument", so the pair is joined into "--up=-y" before parsing.
_SIGNED_AXIS_OPTIONS = frozenset({"--up"})
_SIGNED_AXES = frozenset({"-x", "-y", "-z"})


def _join_signed_axes(args: list[str]) -> list[str]:
    out: list[str] = []
    i = 0
    while i < len(args):
        if args[i] == "--":  # everything after it is positional
            out.extend(args[i:])
            break
        if args[i] in _SIGNED_AXIS_OPTIONS and i + 1 < len(args) and args[i + 1] in _SIGNED_AXES:
            out.append(f"{args[i]}={args[i + 1]}")
            i += 2
            continue
        out.append(args[i])
        i += 1
    return out


def build_parser() -> argparse.ArgumentParser:
    _register_all()
    parser = _Parser(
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
    # --quiet (on the commands that have it) silences progress bars and info lines; warnings stay
    level = logging.DEBUG if args.verbose else logging.WARNING if getattr(args, "quiet", False) else logging.INFO
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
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
        return exit_codes.ERROR
    except KeyboardInterrupt:
        print(f"funart {args.command}: interrupted", file=sys.stderr)
        return exit_codes.INTERRUPTED


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from exc
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _checked(convert: Callable[[str], float], ok: Callable[[float], bool], expected: str) -> Callable[[str], float]:
    """An argparse type: ``convert(text)`` (finite) for which ``ok`` holds, else one line saying what was expected."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not math.isfinite(value) or not ok(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text}")
        return value

    return parse


positive_float = _checked(float, lambda v: v > 0, "a finite number > 0")
non_negative_float = _checked(float, lambda v: v >= 0, "a finite number >= 0")
fraction = _checked(float, lambda v: 0.0 <= v <= 1.0, "a number in [0, 1]")
"""scores and confidences"""
power_of_two = _checked(int, lambda v: v >= 16 and not v & (v - 1), "a power of two >= 16 (16, 32, 64, 128, 256, 512)")
"""an O-Voxel resolution, as ``RunConfig`` requires"""
port_number = _checked(int, lambda v: 0 <= v <= 65535, "a port number from 0 to 65535")
"""a TCP port (0: any free port)"""


_DEVICE = re.compile(r"auto|cpu|cuda(:[0-9]+)?")


def device_name(text: str) -> str:
    """argparse type: auto, cpu, cuda or cuda:N; cuda only where this machine has it (torch is
    imported only for a cuda device)."""
    if not _DEVICE.fullmatch(text):
        raise argparse.ArgumentTypeError(f"expected auto, cpu, cuda or cuda:N, got {text}")
    if text.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise argparse.ArgumentTypeError(f"{text} requested but CUDA is not available on this machine (use cpu or auto)")
        index = int(text.partition(":")[2] or 0)
        if index >= torch.cuda.device_count():
            raise argparse.ArgumentTypeError(f"{text}: this machine has {torch.cuda.device_count()} CUDA device(s)")
    return text


def existing_path(text: str) -> Path:
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{text} does not exist")
    return path


if __name__ == "__main__":
    sys.exit(main())
