"""Camera poses across layouts: checks, text parsing, quaternions, axis conventions, which way is up.

FunArt's poses are camera-to-world ``T_world_cam`` of an OpenCV camera (x right, y down,
z forward) in a right-handed, Z-up world, metres. Layouts differ in three ways, each handled here:

- matrix or quaternion text (``matrix_file``, ``quaternion_pose``);
- OpenGL / ARKit camera axes (x right, y up, looking down -z): ``opengl_to_opencv`` flips y and z;
- a world whose up axis is not +Z: ``up_rotation(axis)`` rotates a named axis onto +Z;
  ``estimate_up`` guesses the axis from the cameras when a layout does not fix it (handheld
  cameras barely roll, so every camera's x axis is close to horizontal and up is the direction
  most orthogonal to all of them; the sign puts the cameras' y axes (image down) downwards).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from funart.errors import InputError
from funart.geometry import is_rigid, make_transform, matrix_from_quat, rotation_between

log = logging.getLogger(__name__)

UP_AXES: dict[str, tuple[float, float, float]] = {
    "x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0), "z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0),
}
"""Names accepted by ``--up``: the layout's world axis that points up (against gravity)."""

SNAP_TO_AXIS_DEG = 10.0
"""An estimated up direction this close to a world axis is taken to be that axis."""

_GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def check_pose(T: np.ndarray, where: str) -> np.ndarray:
    """``T`` as a (4, 4) float64 rigid transform, or an InputError naming ``where``."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(f"{where}: expected a 4 x 4 camera-to-world matrix, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise InputError(f"{where}: the pose has non-finite entries (NaN or inf)")
    if not is_rigid(T, tol=1e-3):
        raise InputError(
            f"{where}: the pose is not a rigid transform (expected an orthonormal rotation with det +1 and last row 0 0 0 1)"
        )
    return T


def load_numbers(path: Path, what: str = "pose file") -> np.ndarray:
    """A whitespace-separated numeric text file ('#' comments) as a 2-D float64 array."""
    if not path.is_file():
        raise InputError(f"{path}: missing {what}")
    try:
        return np.loadtxt(path, comments="#", dtype=np.float64, ndmin=2)
    except (ValueError, OSError) as exc:
        raise InputError(f"{path}: cannot parse the {what} as numbers ({exc})") from exc


def matrix_file(path: Path) -> np.ndarray:
    """A 4 x 4 matrix written as 4 rows of 4 numbers (or one row of 16)."""
    data = load_numbers(path)
    if data.size != 16:
        raise InputError(f"{path}: expected a 4 x 4 matrix (16 numbers), got {data.size} numbers")
    return data.reshape(4, 4)


def quaternion_pose(t_xyz: np.ndarray, q_xyzw: np.ndarray, where: str) -> np.ndarray:
    """(4, 4) from a translation and a unit quaternion (x, y, z, w; Hamilton, scalar last, as TUM
    writes it; reordered to funart.geometry's scalar-first (w, x, y, z))."""
    q = np.asarray(q_xyzw, dtype=np.float64)
    n = float(np.linalg.norm(q))
    if not np.all(np.isfinite(q)) or abs(n - 1.0) > 1e-2:
        raise InputError(f"{where}: expected a unit quaternion qx qy qz qw, got norm {n:.4g}")
    return make_transform(matrix_from_quat(np.r_[q[3], q[:3]]), np.asarray(t_xyz, dtype=np.float64))


def opengl_to_opencv(T_world_glcam: np.ndarray) -> np.ndarray:
    """Camera-to-world pose(s) of an OpenGL camera (y up, looking down -z) -> the OpenCV camera's."""
    return np.asarray(T_world_glcam, dtype=np.float64) @ _GL_TO_CV


def up_rotation(up: np.ndarray | str) -> np.ndarray:
    """(4, 4) rotation T_zup_world taking the world direction ``up`` (a vector or an ``UP_AXES`` name) onto +Z.

    For named axes the result is an exact signed permutation (+Y up -> +90 deg about X;
    -Z up -> 180 deg about X).
    """
    if isinstance(up, str):
        if up not in UP_AXES:
            raise InputError(f"--up: {up!r} is not one of {', '.join(UP_AXES)}")
        vec = np.array(UP_AXES[up])
    else:
        vec = np.asarray(up, dtype=np.float64)
    R = rotation_between(vec, np.array([0.0, 0.0, 1.0]))
    if isinstance(up, str):
        R = np.rint(R)
    return make_transform(R)


@dataclass(frozen=True)
class UpEstimate:
    """Which world direction points up, as the cameras suggest.

    up: (3,) unit vector in the layout's world. axis: the ``UP_AXES`` name it was snapped to
    (None when it lies more than ``SNAP_TO_AXIS_DEG`` from every axis). spread_deg: the RMS
    angle between the cameras' x axes and the horizontal plane (small = the estimate is sharp).
    ambiguous: the cameras' x axes barely vary (all views face one way), so up is only known
    up to the cameras' common pitch.
    """

    up: np.ndarray
    axis: str | None
    spread_deg: float
    ambiguous: bool


def estimate_up(poses: np.ndarray) -> UpEstimate:
    """Up from (N, 4, 4) OpenCV camera-to-world poses (see the module docstring)."""
    R = np.asarray(poses, dtype=np.float64)[:, :3, :3]
    x_axes, y_axes = R[:, :, 0], R[:, :, 1]
    evals, evecs = np.linalg.eigh(x_axes.T @ x_axes / len(R))
    ambiguous = bool(evals[1] < 0.02)  # the x axes span (almost) one direction only
    if ambiguous:
        down = y_axes.mean(axis=0)
        mean_x = x_axes.mean(axis=0)
        up = -(down - np.dot(down, mean_x) * mean_x / max(np.dot(mean_x, mean_x), 1e-12))
    else:
        up = evecs[:, 0]
        if np.dot(y_axes.sum(axis=0), up) > 0:
            up = -up
    up = up / np.linalg.norm(up)
    spread = float(np.degrees(np.sqrt(np.mean(np.arcsin(np.clip(x_axes @ up, -1, 1)) ** 2))))
    axis = None
    for name, vec in UP_AXES.items():
        if np.degrees(np.arccos(np.clip(np.dot(up, vec), -1, 1))) <= SNAP_TO_AXIS_DEG:
            axis = name
    return UpEstimate(up=up, axis=axis, spread_deg=spread, ambiguous=ambiguous)


def z_up_transform(poses: np.ndarray, up: str, layout_up: str | None, layout: str) -> tuple[np.ndarray, dict]:
    """T_zup_world for ``--up`` (an axis name or "auto") and what was decided, for ``RGBDSequence.reader``.

    "auto" takes the layout's documented up axis, or, where a layout documents none, the
    estimate from the cameras (snapped to an axis when close to one).
    """
    if up != "auto":
        return up_rotation(up), {"up": up, "up_source": "--up"}
    if layout_up is not None:
        return up_rotation(layout_up), {"up": layout_up, "up_source": f"the {layout} layout's world"}
    est = estimate_up(poses)
    info = {"up": est.axis or [round(float(v), 6) for v in est.up], "up_source": "estimated from the camera poses",
            "up_spread_deg": round(est.spread_deg, 2)}
    if est.ambiguous:
        log.warning("%s poses: every view faces about one way, so which way is up is uncertain (assumed the cameras' "
                    "mean up direction, %s); pass --up AXIS if the map looks tilted", layout, info["up"])
        info["up_ambiguous"] = True
    return up_rotation(est.axis if est.axis else est.up), info
