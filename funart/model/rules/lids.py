"""Lids: a boundary line across the front's width near the top that continues round a side face;
everything above it is a lid hinged at the back edge (revolute about the front's u)."""

from __future__ import annotations

import numpy as np

from funart.model.rules.config import GeometricConfig
from funart.model.rules.facemap import FaceMap


def _boundary_rows(fm: FaceMap, frac: float) -> np.ndarray:
    boundary = fm.valid & (fm.inplane | fm.behind)
    width = fm.valid.sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(width > 0, boundary.sum(1) / np.maximum(width, 1), 0.0) >= frac


def find_lid(front: FaceMap, side: FaceMap, cfg: GeometricConfig) -> float | None:
    """The height (v, continuous column units) of a lid's bottom line, or None (see the module docstring)."""
    rows = np.flatnonzero(front.valid.any(1))
    if len(rows) < 6:
        return None
    top, bottom = int(rows.max()), int(rows.min())
    lo = top - cfg.lid_top_frac * (top - bottom + 1)
    line_f = _boundary_rows(front, cfg.lid_line_frac)
    line_s = _boundary_rows(side, cfg.lid_side_frac)
    best = None
    for v in range(max(int(np.ceil(lo)), bottom + 2), top - 1):
        if line_f[v] and any(line_s[w] for w in (v - 1, v, v + 1) if 0 <= w < len(line_s)):
            best = v if best is None else best
    if best is None:
        return None
    v_hi = best
    while v_hi + 1 < top - 1 and line_f[v_hi + 1]:
        v_hi += 1
    return (best + v_hi + 1) / 2.0


__all__ = ["find_lid"]
