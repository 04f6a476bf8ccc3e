"""Planar panels of a face map: the candidate doors, drawer fronts and flaps.

Columns of the face image that are neither on an in-plane edge crossing (gaps, grooves,
silhouette) nor behind a depth step are split into 4-connected components; a component at least
``min_panel_m`` on each side that fills ``min_fill`` of its box (holes filled) is a panel, at the
median depth of its columns. Its holes are searched for handles (``funart.model.rules.handles``).
With ``open_panels`` (fused surfaces), a component that fills too little of its box (a table's
apron joined to its legs) is opened by a square ``min_panel_m`` on a side, which cuts off the
strips narrower than a panel, and its remaining parts are tried as panels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from funart.model.rules.config import GeometricConfig
from funart.model.rules.facemap import FaceMap
from funart.model.rules.handles import Handle, panel_handles


@dataclass
class Panel:
    """A planar segment of the face: columns u0..u1, v0..v1 (inclusive), depth (grid units)."""

    u0: int
    u1: int
    v0: int
    v1: int
    depth: float
    fill: float
    handles: list[Handle] = field(default_factory=list)

    @property
    def width(self) -> int:
        return self.u1 - self.u0 + 1

    @property
    def height(self) -> int:
        return self.v1 - self.v0 + 1

    def relative(self, uv: tuple[float, float]) -> tuple[float, float]:
        return (uv[0] - self.u0) / self.width, (uv[1] - self.v0) / self.height

    @property
    def main_handle(self) -> Handle | None:
        if not self.handles:
            return None
        return max(self.handles, key=lambda h: (h.kind == "protrusion", h.size))


def find_panels(fm: FaceMap, cfg: GeometricConfig, voxel_m: float) -> list[Panel]:
    """Panels of one face map (see the module docstring) and the handles inside them."""
    from scipy import ndimage

    free = fm.valid & ~fm.inplane & ~fm.behind
    min_cols = cfg.min_panel_m / voxel_m
    panels: list[Panel] = []
    for comp, sl in _components(free):
        h, w = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        if h < min_cols or w < min_cols:
            continue
        fill = _fill(comp)
        if fill >= cfg.min_fill:
            panels.append(_panel(fm, comp, sl, fill, cfg, voxel_m))
        elif cfg.open_panels:  # strips narrower than a panel (legs) joined to it: cut them off
            k = int(np.ceil(min_cols))
            core = ndimage.binary_opening(comp, np.ones((k, k), dtype=bool)) & comp
            for sub, ssl in _components(core):
                if min(ssl[0].stop - ssl[0].start, ssl[1].stop - ssl[1].start) >= min_cols and _fill(sub) >= cfg.min_fill:
                    full = (slice(sl[0].start + ssl[0].start, sl[0].start + ssl[0].stop), slice(sl[1].start + ssl[1].start, sl[1].start + ssl[1].stop))
                    panels.append(_panel(fm, sub, full, _fill(sub), cfg, voxel_m))
    return panels


def _components(mask: np.ndarray) -> list[tuple[np.ndarray, tuple[slice, slice]]]:
    """4-connected components of a mask: (the component within its box, the box)."""
    from scipy import ndimage

    lab, _ = ndimage.label(mask)
    return [(lab[sl] == i + 1, sl) for i, sl in enumerate(ndimage.find_objects(lab)) if sl is not None]


def _fill(comp: np.ndarray) -> float:
    """Share of its box that a component fills, holes filled."""
    from scipy import ndimage

    return float(ndimage.binary_fill_holes(comp).sum()) / comp.size


def _panel(fm: FaceMap, comp: np.ndarray, sl: tuple[slice, slice], fill: float, cfg: GeometricConfig, voxel_m: float) -> Panel:
    depth = float(np.median(fm.front[sl][comp]))
    panel = Panel(sl[1].start, sl[1].stop - 1, sl[0].start, sl[0].stop - 1, depth, fill)
    panel.handles = panel_handles(fm, panel, comp, cfg, voxel_m)
    return panel


__all__ = ["Panel", "find_panels"]
