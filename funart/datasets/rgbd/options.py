"""What a user may tell a layout reader that the folder does not say: ``SequenceOptions``.

The same options reach every command that reads sequences (``funart run``, ``funart map``,
``funart batch run``): ``--layout``, ``--intrinsics``, ``--depth-scale``, ``--up``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from funart.datasets.rgbd.poses import UP_AXES
from funart.datasets.rgbd.sequence import CameraIntrinsics
from funart.errors import InputError
from funart.fsio import read_json

NAMED_INTRINSICS: dict[str, tuple[float, float, float, float, int, int]] = {
    # TUM RGB-D's published colour-camera calibrations (640 x 480). freiburg1 / freiburg2 also
    # publish radial distortion, which FunArt's pinhole model ignores (the TUM images are not
    # undistorted); freiburg3's images have none.
    "freiburg1": (517.306408, 516.469215, 318.643040, 255.313989, 640, 480),
    "freiburg2": (520.908620, 521.007327, 325.141442, 249.701764, 640, 480),
    "freiburg3": (535.4, 539.2, 320.1, 247.6, 640, 480),
    # The ROS / OpenNI default Kinect calibration TUM suggests for its already-registered depth.
    "kinect-default": (525.0, 525.0, 319.5, 239.5, 640, 480),
}
"""Calibrations ``--intrinsics NAME`` selects; never used unless named."""

_NUMBERS_RE = re.compile(r"^\s*[-+0-9.eE]+(\s*,\s*[-+0-9.eE]+){3}\s*$")


@dataclass(frozen=True)
class SequenceOptions:
    """How to read a sequence folder; defaults mean "as the folder says"."""

    layout: str | None = None
    """force a layout (``funart.datasets.rgbd.LAYOUTS``); default: detect it from the files"""
    intrinsics: str | None = None
    """pinhole intrinsics where the folder has none (TUM) or to replace the folder's: a name from
    ``NAMED_INTRINSICS``, "fx,fy,cx,cy" in pixels, or a JSON file with fx, fy, cx, cy"""
    depth_scale: float | None = None
    """raw depth units per metre of 16-bit depth PNGs (1000: mm); default: the layout's"""
    up: str = "auto"
    """which axis of the layout's world points up ("z", "-y", ...); "auto": the layout's documented
    axis, else estimated from the camera poses"""
    max_time_diff_s: float = 0.02
    """timestamp layouts (TUM): the most two associated samples may differ in time"""

    def __post_init__(self) -> None:
        if self.depth_scale is not None and (isinstance(self.depth_scale, bool) or not math.isfinite(self.depth_scale) or self.depth_scale <= 0):
            raise InputError(f"--depth-scale: expected a positive number of raw units per metre (1000 for mm), got {self.depth_scale!r}")
        if self.up != "auto" and self.up not in UP_AXES:
            raise InputError(f"--up: {self.up!r} is not one of auto, {', '.join(UP_AXES)}")
        if not (math.isfinite(self.max_time_diff_s) and self.max_time_diff_s > 0):
            raise InputError(f"--max-time-diff: expected a positive number of seconds, got {self.max_time_diff_s!r}")

    def key(self) -> dict:
        """JSON-able identity (for caches keyed on how a sequence was read)."""
        return {"layout": self.layout, "intrinsics": self.intrinsics, "depth_scale": self.depth_scale, "up": self.up,
                "max_time_diff_s": self.max_time_diff_s}


def resolve_intrinsics(spec: str, width: int, height: int) -> tuple[CameraIntrinsics, str]:
    """``--intrinsics`` for images of width x height; returns the intrinsics and a description."""
    if spec in NAMED_INTRINSICS:
        fx, fy, cx, cy, w, h = NAMED_INTRINSICS[spec]
        if (w, h) != (width, height):
            raise InputError(f"--intrinsics {spec}: calibrated for {w} x {h} images but the images are {width} x {height}")
        return CameraIntrinsics(fx, fy, cx, cy, width, height), f"--intrinsics {spec}"
    if _NUMBERS_RE.match(spec):
        fx, fy, cx, cy = (float(v) for v in spec.split(","))
        return CameraIntrinsics(fx, fy, cx, cy, width, height), f"--intrinsics {spec}"
    path = Path(spec)
    if not path.is_file():
        raise InputError(
            f"--intrinsics: {spec!r} is neither a calibration name ({', '.join(NAMED_INTRINSICS)}), nor 'fx,fy,cx,cy', nor a JSON file"
        )
    d = read_json(path, "intrinsics")
    if isinstance(d, dict) and isinstance(d.get("intrinsics"), dict):
        d = d["intrinsics"]
    if not isinstance(d, dict) or not all(isinstance(d.get(k), (int, float)) and not isinstance(d.get(k), bool) for k in ("fx", "fy", "cx", "cy")):
        raise InputError(f"{path}: expected a JSON object with numbers fx, fy, cx, cy (pixels)")
    for k, v in (("width", width), ("height", height)):
        if k in d and d[k] != v:
            raise InputError(f"{path}.{k}: {d[k]!r} but the images are {width} x {height}")
    return CameraIntrinsics(float(d["fx"]), float(d["fy"]), float(d["cx"]), float(d["cy"]), width, height), f"--intrinsics {path}"
