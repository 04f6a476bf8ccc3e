"""Anisotropic scaling of a ground-truth articulated object: new shapes from the few human-made ones.

The 44 PartNet-Mobility training objects are all the real geometry the predictor learns from, and
it fits them (26 of 44 right) without transferring to held-out ones (0 of 15). A yaw of 90 deg
only permutes the voxel grid; stretching an object by different factors along x, y and z gives a
wider fridge, a taller cabinet, a flatter drawer: plausible objects of the same kind whose parts,
joints and functional elements are known exactly.

``S = diag(factors)`` maps the object frame at rest to itself. Every mesh vertex ``v -> S v``; a
joint's axis line ``o + t a`` (object frame at rest, for nested parts too) maps to the line
``S o + t S a``, so the new axis is ``S a / |S a|`` through ``S o``. What is exact and what is not:

- the rest geometry is exactly the stretched mesh, and its labels (``transfer_labels`` on it)
  are exact: that is what a predictor trains on;
- prismatic motion is exact: travel along the axis scales by ``|S a|`` (limits, free range);
- a revolute part turns rigidly about its new axis, which is the stretched motion only when the
  stretch is the same in every direction across the hinge; otherwise an open pose of the
  stretched door is sheared against its frame, and a free range (kept in radians) is no longer
  guaranteed collision-free. A part that rests open (some PartNet-Mobility doors) is stretched
  in its open pose, so its closed pose is the sheared one;
- FIEs keep their face indices (the same faces, moved); a grasp frame keeps its rotation with
  its origin moved to ``S t``, exact for axis-aligned handles only.

A negative factor mirrors the object along that axis (a left-hinged door becomes a right-hinged
one): ``S`` then has determinant < 0, mesh winding is restored by trimesh, and a revolute axis is
negated (``M R(a, t) M = R(-M a, t)`` for a mirror ``M``), so its limits and free range keep their
values; a grasp frame's rotation ``R`` becomes the proper ``M R M``.

Part ``extras`` (source provenance such as ``rest_offset`` / ``source_limits``, in the source's
units) are dropped: they describe the unstretched object; ``source["augment_scale"]`` records
the factors. This is augmentation of the rest geometry a predictor sees, not a physical model.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from funart.errors import InputError
from funart.scene import ArticulatedObject, FunctionalElement, Joint, Part


def _factors(factors) -> np.ndarray:
    f = np.asarray(factors, dtype=np.float64)
    if f.shape != (3,) or not np.all(np.isfinite(f)) or np.any(f == 0):
        raise InputError(f"scale_object: factors must be 3 finite non-zero numbers (x, y, z; negative mirrors), got {factors!r}")
    return f


def _scaled_joint(joint: Joint, f: np.ndarray) -> tuple[Joint, float]:
    """(the joint under S, the factor its prismatic travel scales by)."""
    d = f * joint.axis_array
    stretch = float(np.linalg.norm(d))
    travel = stretch if joint.type == "prismatic" else 1.0
    if joint.type != "prismatic" and np.prod(f) < 0:  # a mirror turns rotations the other way round
        d = -d
    limit = (lambda v: None if v is None else v * travel)
    return dataclasses.replace(joint, axis=tuple(d / stretch), origin=tuple(f * joint.origin_array),
                               lower=limit(joint.lower), upper=limit(joint.upper)), travel


def _scaled_fie(fie: FunctionalElement, f: np.ndarray) -> FunctionalElement:
    T = None
    if fie.T_obj_fie is not None:
        T = np.array(fie.T_obj_fie, dtype=np.float64)
        T[:3, 3] *= f
        M = np.diag(np.sign(f))
        T[:3, :3] = M @ T[:3, :3] @ M
    return dataclasses.replace(fie, T_obj_fie=T, extras=dict(fie.extras))


def _scaled_mesh(mesh, f: np.ndarray):
    if mesh is None:
        return None
    out = mesh.copy()
    out.apply_transform(np.diag([*f, 1.0]))
    return out


def scale_object(obj: ArticulatedObject, factors, name: str | None = None) -> ArticulatedObject:
    """``obj`` stretched by ``factors`` = (sx, sy, sz) along its object-frame axes (see module doc).

    Predictions, groundings and scores are dropped: the result is ground truth of a new shape.
    """
    f = _factors(factors)
    parts = []
    for p in obj.parts:
        joint, travel = _scaled_joint(p.joint, f)
        free = None if p.free_range is None else (p.free_range[0] * travel, p.free_range[1] * travel)
        parts.append(Part(p.name, p.label, joint, mesh=_scaled_mesh(p.mesh, f), fies=[_scaled_fie(x, f) for x in p.fies],
                          free_range=free))
    source = {**obj.source, "augment_scale": [float(x) for x in f]}
    return ArticulatedObject(name or obj.name, obj.category, base_mesh=_scaled_mesh(obj.base_mesh, f), parts=parts,
                             base_fies=[_scaled_fie(x, f) for x in obj.base_fies], T_world_obj=np.array(obj.T_world_obj),
                             source=source, extras=dict(obj.extras))


def random_scale_factors(rng: np.random.Generator, max_stretch: float = 1.3) -> tuple[float, float, float]:
    """Three factors drawn log-uniformly in [1 / max_stretch, max_stretch] (positive: no mirror)."""
    if not (isinstance(max_stretch, (int, float)) and math.isfinite(max_stretch) and max_stretch >= 1.0):
        raise InputError(f"random_scale_factors: max_stretch must be a finite number >= 1, got {max_stretch!r}")
    r = math.log(max_stretch)
    return tuple(float(x) for x in np.exp(rng.uniform(-r, r, size=3)))  # type: ignore[return-value]


__all__ = ["random_scale_factors", "scale_object"]
