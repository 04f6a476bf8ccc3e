"""Which O-Voxel cells each rule's part and handle takes (boolean masks over the O-Voxel's rows).

A door / flap / sliding panel is the cells of its box (grown by one cell) within its thickness
behind its front (``panel_thickness``); a drawer also takes the cells behind it down to 1.5 cells before
the object's back (on fused surfaces: to the dense board nearest its front, ``box_back``), within
the box that dense planes bound (``cavity_box``); a lid
everything above its line; handles their protruding (or recessed) cells. Higher-scored parts
claim cells first (``funart.model.rules.predict``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from funart.model.rules.config import GeometricConfig
from funart.model.rules.facemap import FaceMap
from funart.model.rules.handles import Handle
from funart.model.rules.panels import Panel

if TYPE_CHECKING:
    from funart.model.rules.decide import Rule


def _grow(p: Panel, fm: FaceMap) -> tuple[int, int, int, int]:
    H, W = fm.front.shape
    return max(p.u0 - 1, 0), min(p.u1 + 1, W - 1), max(p.v0 - 1, 0), min(p.v1 + 1, H - 1)


def _in_box(fm: FaceMap, box: tuple[int, int, int, int]) -> np.ndarray:
    u0, u1, v0, v1 = box
    return (fm.cell_u >= u0) & (fm.cell_u <= u1) & (fm.cell_v >= v0) & (fm.cell_v <= v1)


def rule_cells(r: Rule, fm: FaceMap, cfg: GeometricConfig, voxel_m: float, back: float, grid_z: np.ndarray, fused: bool = False) -> np.ndarray:
    """(N,) bool cells of a rule's part (see the module docstring); ``fused``: a TSDF surface,
    whose drawer boxes stop at ``box_back`` (on mesh surfaces the front board's own back face is
    such a layer)."""
    max_front = cfg.max_protrude_m / voxel_m
    d = fm.cell_depth
    if r.kind == "lid":
        return grid_z >= r.lid_z + fm.v_offset
    p = r.panel
    box = _grow(p, fm)
    near = _in_box(fm, box) & (d <= p.depth + max_front)
    band = near & (d >= p.depth - panel_thickness(p, fm, cfg, voxel_m))
    if r.kind != "drawer":
        return band
    deep = (d >= back + 1.5) & (d <= p.depth + max_front)
    box = _in_box(fm, cavity_box(p, fm, back, deep & (d < p.depth - 1.0)))
    if not fused:
        return band | (box & deep)
    return band | (box & deep & (d >= box_back(p, fm, box & deep & (d < p.depth - 2.0), back)))


def box_back(p: Panel, fm: FaceMap, sel: np.ndarray, back: float) -> float:
    """Depth (grid units) where a drawer's box ends behind its front: the dense layer (a board
    filling 0.4 of the box's columns: the box's back, often with the carcass back further in)
    nearest the front among the cells ``sel`` behind it, half a cell deep; else 1.5 cells before
    the object's back."""
    if not sel.any():
        return back + 1.5
    layer = np.floor(fm.cell_depth[sel] - back).astype(np.int64)
    counts = np.bincount(layer)
    u0, u1, v0, v1 = int(fm.cell_u[sel].min()), int(fm.cell_u[sel].max()), int(fm.cell_v[sel].min()), int(fm.cell_v[sel].max())
    dense = np.flatnonzero(counts >= 0.4 * (u1 - u0 + 1) * (v1 - v0 + 1))
    if not len(dense):
        return back + 1.5
    return max(back + 1.5, back + float(dense.max()) - 0.5)


def _run(ks: list[int], k: int, step: int) -> list[int]:
    """The run of consecutive values of ``ks`` through ``k`` going in direction ``step``."""
    out = [k]
    while out[-1] + step in ks:
        out.append(out[-1] + step)
    return out


def cavity_box(p: Panel, fm: FaceMap, back: float, deep: np.ndarray) -> tuple[int, int, int, int]:
    """The columns behind a drawer front that its box occupies (u0, u1, v0, v1 inclusive).

    Behind the front's box (grown by one cell) the dense rows / columns (planes: carcass boards,
    the box's own bottom and sides, often sharing cells at this resolution) bound the box: the
    inner-most dense run below the middle is the box bottom (on a carcass board when the run is
    three or more cells thick: its first cell is the board's), a dense row above the middle is
    the board above (drawers have no top), dense columns at the sides are the box's side walls
    (with the carcass side in the outer cell of a thick run). A drawer's box so stops at its
    carcass instead of taking the whole front box's depth."""
    u0, u1 = max(p.u0 - 1, 0), p.u1 + 1
    v0, v1 = max(p.v0 - 1, 0), p.v1 + 1
    extent = max(p.depth - 1.0 - (back + 1.5), 1.0)
    sel = _in_box(fm, (u0, u1, v0, v1)) & deep
    out = {}
    for name, idx, lo, hi, span in (("v", fm.cell_v, v0, v1, u1 - u0 + 1), ("u", fm.cell_u, u0, u1, v1 - v0 + 1)):
        counts = np.bincount(idx[sel] - lo, minlength=hi - lo + 1)[: hi - lo + 1]
        dense = np.flatnonzero(counts >= 0.4 * span * extent).tolist()
        mid = (hi - lo) / 2
        low, high = [k for k in dense if k < mid], [k for k in dense if k > mid]
        if low:
            run = _run(low, max(low), -1)
            new_lo = run[-1] + 1 if len(run) >= 3 else run[-1]
        else:
            new_lo = 1
        if high and name == "v":
            new_hi = min(high) - 1
        elif high:
            run = _run(high, min(high), +1)
            new_hi = run[-1] - 1 if len(run) >= 3 else run[-1]
        else:
            new_hi = hi - lo - 1
        out[name] = (lo + new_lo, lo + max(new_hi, new_lo))
    return out["u"][0], out["u"][1], out["v"][0], out["v"][1]


def panel_thickness(p: Panel, fm: FaceMap, cfg: GeometricConfig, voxel_m: float) -> float:
    """Depth band (grid units) of a hinged panel behind its front: the median over its columns
    of the distance to the nearest surface behind the front layer when that lies within
    ``max_panel_thickness_m`` (thick appliance doors), else ``panel_band_m`` (at least 1.2 cells:
    a cabinet door's two faces often share a cell)."""
    default = max(cfg.panel_band_m / voxel_m, 1.2)
    inside = _in_box(fm, (p.u0, p.u1, p.v0, p.v1))
    d = fm.cell_depth
    behind = inside & (d < p.depth - 0.8) & (d >= p.depth - cfg.max_panel_thickness_m / voxel_m)
    if not behind.any():
        return default
    key = fm.cell_v[behind] * fm.front.shape[1] + fm.cell_u[behind]
    nearest = np.full(fm.front.size, -np.inf)
    np.maximum.at(nearest, key, d[behind])
    found = nearest[np.isfinite(nearest)]
    # columns without a surface that close count as thin
    n_cols = int(inside.any() and (p.width * p.height))
    if len(found) < 0.5 * n_cols:
        return default
    return max(default, float(p.depth - np.median(found)) + 0.7)


def handle_cells(h: Handle, base_depth: float, fm: FaceMap, cfg: GeometricConfig, voxel_m: float) -> np.ndarray:
    """(N,) bool cells of a handle: its columns' cells in front of the panel (protrusions; up to
    ``max_protrude_m``), else from 1.5 cells behind the panel's front (recessed grips)."""
    in_cols = h.columns[fm.cell_v, fm.cell_u]
    d = fm.cell_depth
    top = base_depth + cfg.max_protrude_m / voxel_m
    if h.kind == "protrusion":
        cells = in_cols & (d > base_depth + 0.3) & (d <= top)
        if cells.any():
            return cells
    return in_cols & (d >= base_depth - 1.5) & (d <= top)


__all__ = ["box_back", "cavity_box", "handle_cells", "panel_thickness", "rule_cells"]
