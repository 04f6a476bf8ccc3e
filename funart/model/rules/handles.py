"""Handles and knobs (the rules' FIEs): holes in a panel's face-map component, protruding or recessed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from funart.model.rules.config import GeometricConfig
from funart.model.rules.facemap import FaceMap

if TYPE_CHECKING:
    from funart.model.rules.panels import Panel


@dataclass
class Handle:
    """A handle or knob found in a panel: its columns of the face image, kind and centre."""

    columns: np.ndarray  # (H, W) bool
    kind: str  # "protrusion" | "recess"
    centre: tuple[float, float]  # (u, v) continuous column coordinates

    @property
    def size(self) -> int:
        return int(self.columns.sum())


def panel_handles(fm: FaceMap, panel: Panel, comp: np.ndarray, cfg: GeometricConfig, voxel_m: float) -> list[Handle]:
    """The handles inside one panel: enclosed holes of its component ``comp`` ((h, w) bool over
    the panel's columns) no larger than ``max_handle_*`` that protrude in front of it
    (protrusions) or, with ``recessed_handles``, that do not (recessed grips; a flat hole on the
    panel's border is its outline, not a grip)."""
    from scipy import ndimage

    h, w = comp.shape
    cand = ~comp & np.isfinite(fm.front[panel.v0 : panel.v1 + 1, panel.u0 : panel.u1 + 1])
    lab, _ = ndimage.label(cand)
    out = []
    for i, sl in enumerate(ndimage.find_objects(lab)):
        if sl is None:
            continue
        hh, ww = (sl[0].stop - sl[0].start) * voxel_m, (sl[1].stop - sl[1].start) * voxel_m
        # the hole includes a ring of cells behind a protrusion's step: allow a few cells
        if max(hh, ww) > max(cfg.max_handle_long_m, 6 * voxel_m) or min(hh, ww) > max(cfg.max_handle_short_m, 4.5 * voxel_m):
            continue
        local = lab == i + 1
        if local.sum() < cfg.min_handle_cells:
            continue
        cols = np.zeros_like(fm.valid)
        cols[panel.v0 : panel.v1 + 1, panel.u0 : panel.u1 + 1] = local
        kind = "protrusion" if np.nanmax(fm.front[cols]) > panel.depth + cfg.protrude_vox else "recess"
        if kind == "recess" and not cfg.recessed_handles:
            continue
        if kind == "recess" and (sl[0].start == 0 or sl[1].start == 0 or sl[0].stop == h or sl[1].stop == w):
            continue  # a flat hole on the border is the panel's outline, not a grip
        vv, uu = np.nonzero(cols)
        out.append(Handle(cols, kind, (float(uu.mean()) + 0.5, float(vv.mean()) + 0.5)))
    return out


__all__ = ["Handle", "panel_handles"]
