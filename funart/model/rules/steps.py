"""Fused panels cut where two flat levels meet: doors standing proud of their neighbours.

A fused (TSDF) front hides the few-millimetre gap between an overlay door and the carcass or the
next door, and a door standing proud by less than the depth-step test's ``noisy_step_vox``
leaves no step column either, so one panel spans both. The depth profile still shows it: along
the panel's width (height), the per-column (per-row) median depth of the denoised front stays
on one level for at least a door's width on each side of the cut and changes by more than
``level_step_vox`` across it. A rounded edge, an inset field's dip or a handle change the level
over a few columns only, so neither side is a plateau and nothing is cut.

The pieces between the cuts are another reading of the panel (``face_rules`` offers them as
alternatives): the panel stays whole, each piece keeps the handles whose centre lies in it.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from funart.model.rules.config import GeometricConfig
from funart.model.rules.panels import Panel


def level_cuts(profile: np.ndarray, plateau: int, step: float, flat: float) -> list[int]:
    """Indices c (a cut between c - 1 and c) where the ``plateau`` entries before c and from c on
    each span at most ``flat`` (max - min, NaN ignored) and their medians differ by more than
    ``step``; of cuts closer than ``plateau`` the larger change is kept."""
    n = len(profile)
    found: list[tuple[float, int]] = []
    for c in range(plateau, n - plateau + 1):
        left, right = profile[c - plateau : c], profile[c : c + plateau]
        left, right = left[np.isfinite(left)], right[np.isfinite(right)]
        if len(left) < 0.8 * plateau or len(right) < 0.8 * plateau:
            continue
        if np.ptp(left) > flat or np.ptp(right) > flat:
            continue
        change = abs(float(np.median(right) - np.median(left)))
        if change > step:
            found.append((change, c))
    cuts: list[int] = []
    for change, c in sorted(found, reverse=True):
        if all(abs(c - k) >= plateau for k in cuts):
            cuts.append(c)
    return sorted(cuts)


def step_pieces(front: np.ndarray, panel: Panel, cfg: GeometricConfig, voxel_m: float) -> list[Panel]:
    """The pieces of one panel between its level cuts along u (columns) or, where there are none,
    along v (rows); [] when the panel has no cut (see the module docstring)."""
    sub = front[panel.v0 : panel.v1 + 1, panel.u0 : panel.u1 + 1]
    if np.isfinite(sub).sum() < 16:
        return []
    with warnings.catch_warnings():  # empty rows / columns: NaN, ignored by level_cuts
        warnings.simplefilter("ignore", RuntimeWarning)
        cols, rows = np.nanmedian(sub, axis=0), np.nanmedian(sub, axis=1)
    for profile, lo, plateau, along_u in ((cols, panel.u0, cfg.min_door_m, True), (rows, panel.v0, cfg.min_door_height_m, False)):
        cuts = level_cuts(profile, max(3, int(round(plateau / voxel_m))), cfg.level_step_vox, cfg.level_flat_vox)
        if not cuts:
            continue
        bounds = [lo, *[lo + c for c in cuts], lo + len(profile)]
        pieces = []
        for a, b in zip(bounds, bounds[1:]):
            box = dict(u0=a, u1=b - 1) if along_u else dict(v0=a, v1=b - 1)
            q = replace(panel, **box)
            q.handles = [h for h in panel.handles if q.u0 <= h.centre[0] < q.u1 + 1 and q.v0 <= h.centre[1] < q.v1 + 1]
            pieces.append(q)
        return pieces
    return []


__all__ = ["level_cuts", "step_pieces"]
