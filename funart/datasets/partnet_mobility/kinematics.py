"""Joints of a PartNet-Mobility object: URDF -> object frame, the front direction, re-posing.

Frame. URDF base frames are Z-up (checked on previews of the development objects). The object
frame is p_obj = s * R @ p_urdf + t: R a rotation about z by a multiple of 90 degrees that turns
the object's FRONT to -Y, s the metric scale, t placing the bottom at z = 0 and the centre of the
footprint (xy bounding box at rest, after re-posing) at the origin. The front is read from how
parts open (``front_rotation``): drawers slide out (+q direction of the larger limit), doors and
flaps swing out (horizontal part of the velocity a x (c - o) of the part centroid c, weighted by
its share of the velocity, so lids on top barely count), buttons press in. Only parts whose rest
is one of their limits give a cue: fridge 10905 and box 100189 are modelled with the door / lid
open at rest, which would point the cue the wrong way. When the cues agree (resultant >= 0.6 of
their total weight, weight >= 0.5) the front is the URDF axis (+-x, +-y) nearest to their mean;
otherwise PartNet's canonical front, URDF -x, is used. Knobs, switches, wheels and spouts give no
cue.

Joints. Axis and origin are the URDF joint frame at rest, mapped into the object frame (axes
normalised: a few URDFs have non-unit axes, e.g. 45213 ``0 0 0.1``; travel is read along the
unit axis as SAPIEN does); revolute limits stay radians, prismatic limits are scaled to m. The
true opening direction is kept (URDF axis sign and limits as published).

Rest outside the range. Dishwasher 11826 publishes racks at q = 0 with range [0.076, 0.66]
units. Such a joint is re-posed to the nearest limit q0 (``repose``: its body and the joints of
its sub-tree moved by the joint motion at q0) and its range shifted by -q0, so the observed state
is a legal one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from funart.datasets.partnet_mobility.annotations import MobilityEntry
from funart.datasets.partnet_mobility.urdf import Urdf, UrdfJoint
from funart.geometry import rotation_about_axis
from funart.scene import Joint


@dataclass
class JointSpec:
    """A movable joint in the URDF base frame at rest (source units) or, later, the object frame."""

    link: str
    urdf_joint: str
    type: str
    axis: np.ndarray  # (3,) unit
    origin: np.ndarray  # (3,) point on the axis
    lower: float | None
    upper: float | None
    parent_body: str  # BASE or a movable link name
    axis_norm: float  # norm of the published axis
    rest_offset: float | None = None  # q0 of a re-posed joint (object units)

    def joint(self, parent: str) -> Joint:
        """The scene ``Joint`` (continuous joints without limits) with ``parent`` as its parent."""
        lower, upper = (None, None) if self.type == "continuous" else (self.lower, self.upper)
        axis = self.axis / np.linalg.norm(self.axis)
        return Joint(self.type, tuple(float(a) for a in axis), tuple(float(o) for o in self.origin), lower, upper, parent)  # type: ignore[arg-type]

    def rigid(self, R: np.ndarray, s: float, t: np.ndarray) -> None:
        """Map into another frame: p -> s R p + t (prismatic limits scaled by s)."""
        self.axis = R @ self.axis
        self.origin = s * (R @ self.origin) + t
        if self.type == "prismatic":
            self.lower, self.upper = self.lower * s, self.upper * s  # type: ignore[operator]


def joint_specs(urdf: Urdf) -> dict[str, JointSpec]:
    """Every movable joint by child link, URDF base frame at rest."""
    T_rest = urdf.rest_transforms()
    out: dict[str, JointSpec] = {}
    for name in urdf.order:
        j = urdf.joints.get(name)
        if j is None or j.type == "fixed":
            continue
        T_base_joint = T_rest[j.parent] @ j.T_parent_joint
        norm = float(np.linalg.norm(j.axis))
        axis = T_base_joint[:3, :3] @ (j.axis / norm)
        axis = axis / np.linalg.norm(axis)
        out[name] = JointSpec(name, j.name, j.type, axis, T_base_joint[:3, 3].copy(), j.lower, j.upper, urdf.body_key(j.parent), norm)
    return out


def limits_agree(j: UrdfJoint, mv: MobilityEntry) -> bool:
    """URDF limits equal mobility_v2.json's (degrees for hinges, modulo 360; sign flipped with the axis)."""
    if j.type == "continuous":
        return mv.no_limit or mv.limit is None
    if mv.limit is None or mv.direction is None:
        return True
    lo, hi = sorted(mv.limit)
    if j.type == "revolute":
        lo, hi = math.radians(lo), math.radians(hi)
    if float(j.axis @ mv.direction) < 0:
        lo, hi = -hi, -lo
    d = np.array([j.lower, j.upper]) - np.array([lo, hi])
    if j.type == "revolute":
        turns = d / (2 * math.pi)
        return bool(np.allclose(turns, np.round(turns), atol=1e-4) and abs(turns[0] - turns[1]) < 1e-4)
    return bool(np.allclose(d, 0.0, atol=1e-6))


def cross_check(urdf: Urdf, mobility: dict[int, MobilityEntry], links: list[str]) -> list[str]:
    """Notes where the URDF disagrees with mobility_v2.json (axis direction or limits)."""
    notes = []
    for link in links:
        head, _, tail = link.partition("_")
        mv = mobility.get(int(tail)) if head == "link" and tail.isdigit() else None
        j = urdf.joints[link]
        if mv is None or mv.direction is None or not np.linalg.norm(mv.direction) > 0:
            continue
        cos = abs(float(j.axis @ mv.direction) / (np.linalg.norm(j.axis) * np.linalg.norm(mv.direction)))
        if cos < 0.999:
            notes.append(f"joint {j.name}: URDF axis {j.axis.tolist()} is not parallel to mobility_v2.json direction {mv.direction.tolist()}")
        elif not limits_agree(j, mv):
            notes.append(f"joint {j.name}: URDF limits [{j.lower}, {j.upper}] differ from mobility_v2.json limit {mv.limit} (the URDF is used)")
    return notes


def centroid(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted centroid of a triangle soup; (3,)."""
    tri = vertices[faces]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if area.sum() <= 0:
        return vertices.mean(0)
    return (tri.mean(1) * area[:, None]).sum(0) / area.sum()


_CUE_LABELS = ("door", "flap", "drawer", "lid", "button", "sliding_door", "window")


def front_cue(spec: JointSpec, label: str, centre: np.ndarray | None) -> tuple[np.ndarray, float] | None:
    """(unit horizontal direction, weight) in which the part opens out of the object, or None."""
    if spec.type == "continuous" or label not in _CUE_LABELS:
        return None
    lo, hi = spec.lower or 0.0, spec.upper or 0.0
    sign = 1.0 if abs(hi) >= abs(lo) else -1.0
    if min(abs(lo), abs(hi)) > 1e-3 * max(abs(lo), abs(hi), 1e-9):
        return None  # rest is not at a limit: the part may be modelled open (fridge 10905, box 100189)
    if spec.type == "prismatic":
        d = sign * spec.axis * (-1.0 if label == "button" else 1.0)
    else:
        if centre is None:
            return None
        d = sign * np.cross(spec.axis, centre - spec.origin)
    norm = float(np.linalg.norm(d))
    h = np.array([d[0], d[1], 0.0])
    hn = float(np.linalg.norm(h))
    if norm < 1e-9 or hn < 1e-9:
        return None
    return h / hn, hn / norm


# PartNet-Mobility's canonical front is -x of the URDF base frame (drawers of most cabinets and
# tables slide along -x; the native frame has the front at +z, and the base joint's rpy maps it).
CANONICAL_FRONT_URDF = np.array([-1.0, 0.0, 0.0])
_AXES = {"+x": np.array([1.0, 0, 0]), "-x": np.array([-1.0, 0, 0]), "+y": np.array([0, 1.0, 0]), "-y": np.array([0, -1.0, 0])}


def front_rotation(cues: list[tuple[np.ndarray, float]]) -> tuple[np.ndarray, str, str, dict]:
    """R (3, 3) about z turning the front to -Y, the front axis name, how it was decided, stats."""
    total = sum(w for _, w in cues)
    resultant = np.sum([d * w for d, w in cues], axis=0) if cues else np.zeros(3)
    agreement = float(np.linalg.norm(resultant) / total) if total > 0 else 0.0
    stats = {"n_cues": len(cues), "weight": round(total, 4), "agreement": round(agreement, 4)}
    if total >= 0.5 and agreement >= 0.6:
        front_from, direction = "motion", resultant
    else:
        front_from, direction = "canonical", CANONICAL_FRONT_URDF
    name = max(_AXES, key=lambda k: float(_AXES[k] @ direction))
    f = _AXES[name]
    angle = -math.pi / 2 - math.atan2(f[1], f[0])
    R = np.round(rotation_about_axis([0, 0, 1], angle), 12)
    R[np.abs(R) < 1e-9] = 0.0
    return R, name, front_from, stats


def subtree(specs: dict[str, JointSpec], link: str) -> list[str]:
    """``link`` and every movable link below it (through their parent bodies)."""
    children: dict[str, list[str]] = {}
    for name, spec in specs.items():
        children.setdefault(spec.parent_body, []).append(name)
    out, todo = [], [link]
    while todo:
        node = todo.pop(0)
        out.append(node)
        todo.extend(children.get(node, []))
    return out


def repose(specs: dict[str, JointSpec], move_body) -> list[str]:
    """Re-pose every joint whose rest q = 0 lies outside its range to the nearest limit.

    move_body(link, M): moves that body's geometry by the rigid (4, 4) motion M (object frame).
    The joints of the sub-tree are moved too and the joint's range shifted by -q0 (recorded in
    ``spec.rest_offset``). Returns the links re-posed.
    """
    out = []
    for link, spec in specs.items():
        if spec.lower is None or spec.lower <= 0.0 <= spec.upper:  # type: ignore[operator]
            continue
        q0 = spec.lower if spec.lower > 0.0 else spec.upper
        M = Joint(spec.type, tuple(spec.axis), tuple(spec.origin), min(q0, 0.0), max(q0, 0.0)).motion(float(q0))  # type: ignore[arg-type]
        for member in subtree(specs, link):
            move_body(member, M)
            if member != link:
                sub = specs[member]
                sub.axis = M[:3, :3] @ sub.axis
                sub.origin = M[:3, :3] @ sub.origin + M[:3, 3]
        spec.rest_offset = float(q0)
        spec.lower, spec.upper = spec.lower - q0, spec.upper - q0  # type: ignore[operator]
        out.append(link)
    return out


__all__ = [
    "CANONICAL_FRONT_URDF",
    "JointSpec",
    "centroid",
    "cross_check",
    "front_cue",
    "front_rotation",
    "joint_specs",
    "limits_agree",
    "repose",
    "subtree",
]
