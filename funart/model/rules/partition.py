"""Fused panels that hold several handles, cut into one panel per handle.

A fused (TSDF) front hides the few-millimetre gaps between doors and drawers, so one panel often
spans a whole front: two doors under a drawer, a drawer stack beside a door. Its handles survive
(``denoised`` keeps protruding columns), and every door or drawer has one handle, so the handles
say where the parts are:

- handles are grouped into rows (their v extents overlap); consecutive rows are cut apart at the
  middle of the free band between them (from the top of the lower row's handles to the bottom of
  the upper row's);
- within a row, side-by-side handles are cut apart at the middle of the free band between them;
- a row of three or more handles is a control strip (knobs, buttons) and stays one piece, which
  ``rule_for_panel`` then refuses;
- handles much smaller than the panel's largest (``min_rel_size``) are noise blobs of the fused
  surface and cut nothing.
- a cut that would leave a piece under ``min_piece`` columns on a side (a light switch's two
  rockers on one small plate) is not made: the panel stays whole.

Each piece keeps the parent's depth and fill and holds its row's handles (one, or the strip's).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from funart.model.rules.panels import Panel


def _extent(h, axis: int) -> tuple[int, int]:
    """(first, last) row (axis 0) or column (axis 1) of a handle's (anything with ``columns``), inclusive."""
    idx = np.flatnonzero(h.columns.any(axis=1 - axis))
    return int(idx.min()), int(idx.max())


def extent_groups(handles: list, axis: int) -> list[list]:
    """Handles (or insets: anything with ``columns``) grouped by overlapping extents along
    ``axis`` (0 = v rows, 1 = u columns), in order."""
    out: list[list] = []
    hi = -1
    for h in sorted(handles, key=lambda h: _extent(h, axis)[0]):
        lo_h, hi_h = _extent(h, axis)
        if out and lo_h <= hi:
            out[-1].append(h)
            hi = max(hi, hi_h)
        else:
            out.append([h])
            hi = hi_h
    return out


def cut_bands(groups: list[list], axis: int, lo: int, hi: int) -> list[tuple[int, int]]:
    """Inclusive (start, end) bands along ``axis`` covering lo..hi, one per group, cut mid-way
    between consecutive groups' extents."""
    bounds = [lo]
    for a, b in zip(groups, groups[1:]):
        top = max(_extent(h, axis)[1] for h in a)
        bottom = min(_extent(h, axis)[0] for h in b)
        bounds.append((top + bottom + 1) // 2)
    bounds.append(hi + 1)
    return [(bounds[k], bounds[k + 1] - 1) for k in range(len(groups))]


def partition_by_handles(panel: Panel, min_rel_size: float = 0.2, min_size: int = 4, min_piece: float = 0.0) -> list[Panel]:
    """The pieces of one fused panel, one per handle (see the module docstring); ``[panel]`` when
    it holds fewer than two handles that count or a piece would be under ``min_piece`` columns
    (``GeometricConfig.min_panel_m`` in cells) wide or tall."""
    if not panel.handles:
        return [panel]
    largest = max(h.size for h in panel.handles)
    handles = [h for h in panel.handles if h.size >= max(min_size, min_rel_size * largest)]
    if len(handles) < 2:
        return [panel]
    pieces = []
    rows = extent_groups(handles, 0)
    for (v0, v1), row in zip(cut_bands(rows, 0, panel.v0, panel.v1), rows):
        if len(row) >= 3:  # a control strip: one piece, refused by rule_for_panel
            pieces.append(replace(panel, v0=v0, v1=v1, handles=row))
            continue
        cols = extent_groups(row, 1)
        for (u0, u1), col in zip(cut_bands(cols, 1, panel.u0, panel.u1), cols):
            pieces.append(replace(panel, u0=u0, u1=u1, v0=v0, v1=v1, handles=col))
    if any(min(p.width, p.height) < min_piece for p in pieces if len(p.handles) < 3):  # a strip is refused anyway
        return [panel]
    return pieces


__all__ = ["cut_bands", "extent_groups", "partition_by_handles"]
