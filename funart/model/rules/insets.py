"""Handle-less fused panels cut by their doors' inset fields.

A fused (TSDF) front hides the gaps between doors, and where no handle survives (flush pulls,
handles below the surface's noise) one panel spans the whole front. Framed doors (shaker and
raised-panel doors, glazed oven doors) still show their field: a rectangle a few millimetres
behind the frame around it, enclosed by that frame. Each such field is one door, so:

- an inset is a 4-connected region of the panel's columns lying more than ``inset_depth_vox``
  behind the panel's frame level (the 75th percentile of its depths; a field's area is often
  half the panel's), opened by 3 x 3 columns against noise, at least ``inset_min_m`` on each
  side, filling ``min_fill`` of its box and touching no edge of the panel (a slanted or curved
  front's low side reaches an edge; a field has its frame all round);
- a panel with two or more insets is cut into one piece per inset: its box grown by the frame
  width (``inset_frame_m``), never past the mid-way cut between neighbouring insets (the row /
  column grouping of ``funart.model.rules.partition``) nor the panel's edges. Whatever lies
  outside the pieces (the carcass between doors, a table's legs) is no part;
- a single inset says less (the panel may be the door, or a glazed door's window): the panel
  stays whole and ``face_rules`` offers the one piece as another reading of it (an alternative).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from funart.model.rules.config import GeometricConfig
from funart.model.rules.panels import Panel
from funart.model.rules.partition import cut_bands, extent_groups


@dataclass
class Inset:
    """An inset field of a panel: its columns of the face image (H, W) bool."""

    columns: np.ndarray


def panel_insets(front: np.ndarray, panel: Panel, cfg: GeometricConfig, voxel_m: float) -> list[Inset]:
    """The inset fields of one panel of a (denoised) front (see the module docstring)."""
    from scipy import ndimage

    sub = front[panel.v0 : panel.v1 + 1, panel.u0 : panel.u1 + 1]
    valid = np.isfinite(sub)
    if valid.sum() < 16:
        return []
    level = float(np.percentile(sub[valid], 75.0))
    with np.errstate(invalid="ignore"):
        low = valid & (sub < level - cfg.inset_depth_vox)
    low = ndimage.binary_opening(low, np.ones((3, 3), dtype=bool))
    lab, _ = ndimage.label(low)
    min_cols = cfg.inset_min_m / voxel_m
    h, w = sub.shape
    out = []
    for i, sl in enumerate(ndimage.find_objects(lab)):
        if sl is None:
            continue
        hh, ww = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        if hh < min_cols or ww < min_cols:
            continue
        if sl[0].start == 0 or sl[1].start == 0 or sl[0].stop == h or sl[1].stop == w:
            continue  # no frame on that side: a slanted front's low edge, not a field
        local = lab == i + 1
        if local[sl].sum() < cfg.min_fill * hh * ww:
            continue
        cols = np.zeros(front.shape, dtype=bool)
        cols[panel.v0 : panel.v1 + 1, panel.u0 : panel.u1 + 1] = local
        out.append(Inset(cols))
    return out


def inset_pieces(panel: Panel, insets: list[Inset], frame_cols: float) -> list[Panel]:
    """One piece per inset (see the module docstring), none without insets. ``frame_cols``: how
    far a piece reaches beyond its inset's box (columns)."""
    g = int(round(frame_cols))
    pieces = []
    rows = extent_groups(insets, 0)
    for (v_lo, v_hi), row in zip(cut_bands(rows, 0, panel.v0, panel.v1), rows):
        cols = extent_groups(row, 1)
        for (u_lo, u_hi), col in zip(cut_bands(cols, 1, panel.u0, panel.u1), cols):
            vv, uu = np.nonzero(np.logical_or.reduce([s.columns for s in col]))
            pieces.append(replace(panel, u0=max(u_lo, int(uu.min()) - g), u1=min(u_hi, int(uu.max()) + g),
                                  v0=max(v_lo, int(vv.min()) - g), v1=min(v_hi, int(vv.max()) + g), handles=[]))
    return pieces


__all__ = ["Inset", "inset_pieces", "panel_insets"]
