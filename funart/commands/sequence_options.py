"""The options of every command that reads an RGB-D sequence folder (``funart run``, ``funart map``).

They map one-to-one onto ``funart.datasets.rgbd.SequenceOptions`` (how to read the folder; its
defaults are theirs) plus ``--force`` (fuse a sequence that fails the plausibility checks). Kept
free of heavy imports so ``funart --help`` stays fast (the defaults are read when parsing).
"""

from __future__ import annotations

import argparse

from funart.cli_options import ConfigDefault

LAYOUT_CHOICES = ("funart", "scannet", "scannetpp", "tum", "replica")
"""--layout (funart.datasets.rgbd.LAYOUTS; kept here so the CLI starts without importing the readers)"""

UP_CHOICES = ("auto", "x", "-x", "y", "-y", "z", "-z")


def add_sequence_options(p: argparse.ArgumentParser) -> None:
    """--layout, --intrinsics, --depth-scale, --up, --max-time-diff, --force."""
    g = p.add_argument_group("sequence folder")
    g.add_argument("--layout", choices=LAYOUT_CHOICES, default=None,
                   help="read the folder as this layout (default: detect it from its files; see the README's RGB-D layouts)")
    g.add_argument("--intrinsics", default=None, metavar="SPEC",
                   help="pinhole intrinsics where the folder has none (TUM) or to replace its own: freiburg1|freiburg2|freiburg3|"
                        "kinect-default, 'fx,fy,cx,cy' (pixels) or a JSON file with fx, fy, cx, cy")
    g.add_argument("--depth-scale", type=float, default=None, metavar="UNITS_PER_M",
                   help="raw units per metre of 16-bit depth PNGs (1000: mm; default: the layout's: TUM 5000, Replica 6553.5)")
    g.add_argument("--up", choices=UP_CHOICES, default=_default("up"),
                   help="the axis of the folder's world that points up; FunArt rotates it onto +Z (default %(default)s: the layout's "
                        "documented axis, else estimated from the camera poses)")
    g.add_argument("--max-time-diff", type=float, default=_default("max_time_diff_s"), metavar="SECONDS",
                   help="timestamped layouts (TUM): the most a depth frame's colour frame and pose may be apart in time (default %(default)s)")
    g.add_argument("--force", action="store_true",
                   help="fuse even when the plausibility checks (depth units, pose convention, up axis) fail")


def _default(name: str) -> ConfigDefault:
    return ConfigDefault("funart.datasets.rgbd.options:SequenceOptions", name)


def sequence_fields(args: argparse.Namespace) -> dict:
    """The RunConfig / SequenceOptions fields of the parsed options (SequenceOptions' defaults where a
    command has none of them, e.g. ``funart demo``)."""
    dests = {"layout": "layout", "intrinsics": "intrinsics", "depth_scale": "depth_scale", "up": "up", "max_time_diff_s": "max_time_diff"}
    return {name: getattr(args, dest) if hasattr(args, dest) else _default(name).value() for name, dest in dests.items()}
