"""Bar handles on fused fronts: which edge a handle-bar points the hinge away from.

A fused (TSDF) front keeps a bar handle only as a low ridge (a few millimetres at R = 64, under
the handle test's protrusion level) or joins it to the panel's border, so ``panel_handles``
often misses it, and a door without a handle gets a vertical hinge by the centre-line guess. A
bar still shows in the depth profile: a band of rows (columns) no taller (wider) than a handle
(``max_handle_short_m``), where most of the panel's width (height) stands more than
``bar_vox`` in front of the panel's level (the 75th percentile of its depths), with lower
surface on both sides of the band. Its long axis says how the part moves: a handle bar runs
along the edge opposite the hinge, so

- a horizontal bar near the top (bottom) of a door's panel makes it a flap hinged at the bottom
  (top): an oven's or a hutch's drop-down door;
- a vertical bar near a side keeps it a door (and is the guard: a raised rim round a panel shows
  bars on every side and decides nothing).

The search box is the panel's grown by ``grow`` cells across the bar (an inset field's door has
its bar on the frame just outside the field's piece).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funart.model.rules.config import GeometricConfig
from funart.model.rules.panels import Panel


@dataclass(frozen=True)
class Bar:
    """A ridge across a panel: ``axis`` "u" (horizontal, runs along u) or "v" (vertical); its
    centre's position across the panel (0 = its v0 / u0 edge, 1 = its v1 / u1 edge)."""

    axis: str
    rel: float


def _bands(flags: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (start, end) runs of True in a 1D bool array."""
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def panel_bars(front: np.ndarray, panel: Panel, cfg: GeometricConfig, voxel_m: float, grow: int = 0) -> list[Bar]:
    """The bars of one panel of a (denoised) front (see the module docstring)."""
    own = front[panel.v0 : panel.v1 + 1, panel.u0 : panel.u1 + 1]
    if np.isfinite(own).sum() < 16:
        return []
    level = float(np.nanpercentile(own, 75.0))
    max_cols = cfg.max_handle_short_m / voxel_m
    H, W = front.shape
    out = []
    for axis in ("u", "v"):
        if axis == "u":  # rows across the panel's width, box grown up and down
            lo, hi, span_lo, span_hi = panel.v0, panel.v1, panel.u0, panel.u1
            a, b = max(0, lo - grow), min(H - 1, hi + grow)
            box = front[a : b + 1, span_lo : span_hi + 1]
        else:  # columns across the panel's height, box grown left and right
            lo, hi, span_lo, span_hi = panel.u0, panel.u1, panel.v0, panel.v1
            a, b = max(0, lo - grow), min(W - 1, hi + grow)
            box = front[span_lo : span_hi + 1, a : b + 1].T
        with np.errstate(invalid="ignore"):
            raised = np.nan_to_num(box - level, nan=-np.inf) > cfg.bar_vox
        frac = raised.sum(1) / max(1, span_hi - span_lo + 1)
        for s, e in _bands(frac >= cfg.bar_frac):
            if s == 0 or e == len(frac) - 1 or e - s + 1 > max_cols:
                continue  # no lower surface beyond it (a step, the border) or too wide for a handle
            centre = (s + e + 1) / 2 + a
            out.append(Bar(axis, float(np.clip((centre - lo) / (hi - lo + 1), 0.0, 1.0))))
    return out


def bar_flap_hinge(bars: list[Bar], edge_frac: float) -> str | None:
    """"v0" / "v1" (the flap's hinge) when a horizontal bar lies near the top / bottom edge and
    no vertical bar near a side; else None."""
    if any(b.axis == "v" and min(b.rel, 1 - b.rel) < edge_frac for b in bars):
        return None
    top = any(b.axis == "u" and b.rel > 1 - edge_frac for b in bars)
    bottom = any(b.axis == "u" and b.rel < edge_frac for b in bars)
    if top == bottom:
        return None  # none, or a rim top and bottom: nothing decided
    return "v0" if top else "v1"


__all__ = ["Bar", "bar_flap_hinge", "panel_bars"]
