"""The joint a rule implies for its part, in the face map's terms (axis in the O-Voxel's metric
frame, origin in grid units), with the opening direction resolved (doors and flaps swing
outwards, drawers pull out, lids lift)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from funart.model.rules.config import GeometricConfig
from funart.model.rules.facemap import FaceMap

if TYPE_CHECKING:
    from funart.model.rules.decide import Rule


def rule_joint(r: Rule, fm: FaceMap, cfg: GeometricConfig, back: float, voxel_m: float) -> tuple[str, np.ndarray, np.ndarray, float, str]:
    """(joint type, unit axis (metric frame), origin (GRID units), range span, part label).

    Edges sit mid-gap (half a cell outside the panel's columns); hinge lines lie half a cell
    behind the front; directions open outwards (right-hand rule: a door hinged on its u0 edge
    turns about -z, a flap hinged at its bottom about +u, a lid hinged at the back about -u)."""
    f, u, z = fm.vectors()
    if r.kind == "lid":
        valid_u = np.flatnonzero(fm.valid.any(0))
        uc = (valid_u.min() + valid_u.max() + 1) / 2
        return "revolute", -u, fm.grid_point(uc, r.lid_z, back + 0.5), cfg.lid_span_rad, "lid"
    p = r.panel
    u0, u1, v0, v1 = p.u0 - 0.5, p.u1 + 1.5, p.v0 - 0.5, p.v1 + 1.5
    uc, vc, depth = (u0 + u1) / 2, (v0 + v1) / 2, p.depth - 0.5
    if r.kind == "door":
        hinge_u = u0 if r.hinge == "u0" else u1
        return "revolute", (-z if r.hinge == "u0" else z), fm.grid_point(hinge_u, vc, depth), cfg.door_span_rad, "door"
    if r.kind == "flap":
        hinge_v = v0 if r.hinge == "v0" else v1
        return "revolute", (u if r.hinge == "v0" else -u), fm.grid_point(uc, hinge_v, depth), cfg.flap_span_rad, "flap"
    origin = fm.grid_point(uc, vc, p.depth)
    if r.kind == "drawer":
        return "prismatic", f, origin, float(cfg.drawer_travel_frac * max(p.depth - back, 1.0) * voxel_m), "drawer"
    return "prismatic", (u if r.hinge == "+u" else -u), origin, float(0.9 * p.width * voxel_m), "sliding_door"


__all__ = ["rule_joint"]
