"""Joints: (type, unit axis, origin on the axis line, range) in the object frame at rest.

Conventions (../shared/CONVENTIONS.md): the observed state is q = 0 and lies inside
[lower, upper]; positive q rotates about +axis by the right-hand rule (revolute, continuous)
or translates along +axis (prismatic). Continuous joints have no limits (None, not +-pi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from funart.errors import SceneFormatError, listed, shown
from funart.geometry import make_transform, rotation_about_axis

JointType = Literal["revolute", "continuous", "prismatic", "fixed"]
PartKind = Literal["rotational", "prismatic", "fixed"]

JOINT_TYPES: tuple[str, ...] = get_args(JointType)
PART_KINDS: tuple[str, ...] = get_args(PartKind)
KIND_OF_JOINT: dict[str, str] = {
    "revolute": "rotational",
    "continuous": "rotational",
    "prismatic": "prismatic",
    "fixed": "fixed",
}
AXIS_UNIT_TOL = 1e-6
BASE = "base"  # name of the object's root body, the default joint parent


def _vec3(value, field: str) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SceneFormatError(f"{field}: expected 3 numbers, got {shown(value)}") from exc
    if arr.shape != (3,):
        raise SceneFormatError(f"{field}: expected 3 numbers, got shape {arr.shape} ({shown(value)})")
    if not np.all(np.isfinite(arr)):
        raise SceneFormatError(f"{field}: expected finite numbers, got {arr.tolist()}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _limit(value, field: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise SceneFormatError(f"{field}: expected a number or null, got {shown(value)}")
    if not math.isfinite(float(value)):
        raise SceneFormatError(f"{field}: expected a finite number, got {shown(value)}")
    return float(value)


@dataclass(frozen=True)
class Joint:
    """A 1-DoF joint of a part relative to its parent (object frame at rest, m / rad).

    axis: unit 3-vector. origin: a point on the axis line (for prismatic joints any point of
    the part, conventionally its centre). lower/upper: range in rad (revolute) or m (prismatic),
    None for continuous and fixed joints. parent: name of the parent part or ``"base"``.
    """

    type: JointType
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lower: float | None = None
    upper: float | None = None
    parent: str = BASE

    def __post_init__(self) -> None:
        if self.type not in JOINT_TYPES:
            raise SceneFormatError(f"joint.type: unknown joint type {self.type!r}, expected one of {listed(JOINT_TYPES)}")
        axis = _vec3(self.axis, "joint.axis")
        norm = float(np.linalg.norm(axis))
        if abs(norm - 1.0) > AXIS_UNIT_TOL:
            raise SceneFormatError(f"joint.axis: expected a unit vector, got [{listed(axis)}] (norm {norm:.6g})")
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "origin", _vec3(self.origin, "joint.origin"))
        lower = _limit(self.lower, "joint.lower")
        upper = _limit(self.upper, "joint.upper")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        if self.type in ("revolute", "prismatic"):
            if lower is None or upper is None:
                raise SceneFormatError(f"joint: a {self.type} joint needs lower and upper limits, got {lower!r}, {upper!r}")
            if lower > upper:
                raise SceneFormatError(f"joint: lower limit {lower} > upper limit {upper}")
            if not (lower <= 0.0 <= upper):
                raise SceneFormatError(
                    f"joint: the rest state q=0 must lie inside [lower, upper], got [{lower}, {upper}]"
                )
        elif lower is not None or upper is not None:
            raise SceneFormatError(f"joint: a {self.type} joint has no limits, got lower={lower!r} upper={upper!r}")
        if not isinstance(self.parent, str) or not self.parent:
            raise SceneFormatError(f"joint.parent: expected a part name or 'base', got {self.parent!r}")

    @property
    def kind(self) -> PartKind:
        """Motion kind of the part this joint moves: rotational, prismatic or fixed."""
        return KIND_OF_JOINT[self.type]  # type: ignore[return-value]

    @property
    def limits(self) -> tuple[float, float] | None:
        return None if self.lower is None else (self.lower, self.upper)  # type: ignore[return-value]

    @property
    def axis_array(self) -> np.ndarray:
        return np.array(self.axis)

    @property
    def origin_array(self) -> np.ndarray:
        return np.array(self.origin)

    def motion(self, q: float) -> np.ndarray:
        """(4, 4) rigid motion of the child at joint value ``q``, in the parent's rest frame."""
        if self.type == "fixed" or q == 0.0:
            return np.eye(4)
        axis, origin = self.axis_array, self.origin_array
        if self.type == "prismatic":
            return make_transform(translation=q * axis)
        R = rotation_about_axis(axis, q)
        return make_transform(R, origin - R @ origin)

    def with_limits(self, lower: float | None, upper: float | None) -> "Joint":
        return Joint(self.type, self.axis, self.origin, lower, upper, self.parent)
