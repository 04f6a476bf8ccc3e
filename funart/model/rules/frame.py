"""The rules' own upright, front-facing grid for scanned objects: yaw and front from the cells.

Map instances reach the rules in a world-aligned frame (``funart.pipeline.predict``: no yaw is
estimated), so a cabinet turned by a few degrees shows the face maps a slanted front, and the
face whose rules score highest is often the back: against a wall the back is never observed, and
looking at the object from there shows the inside of the front shell, with the same gaps. Both
are fixed here, from the cells alone:

- yaw: the rotation about z (through the grid centre) within +-45 deg that makes the cells'
  x and y projections sharpest (sum of squared counts in one-cell bins, searched in
  ``yaw_step_deg`` steps): planar boards then fall into single columns. A single large board
  (a door standing open in the scan) can outweigh the carcass in that sum while it is sharp
  along one axis only, so the sum's choice is checked against the product of the two axes'
  sharpness (each relative to its median over the searched angles): where the product's own
  best is more than 3 deg away and over 10 % sharper, the carcass (sharp both ways) is there;
- fronts: in that rotated grid, per horizontal direction the share of the face's columns that
  a cell near its outer plane (within ``band`` of the 98th percentile along it) covers; of two
  opposite faces the one whose coverage exceeds the other's by ``margin`` or more is kept (the
  observed side of an object whose back, or a side in a corner, faces a wall), else both. The
  rules then choose among the kept faces as before.

``RulesFrame`` maps grid points and directions between the O-Voxel's grid and the rotated one.
Mesh surfaces (GT-mesh O-Voxels: already upright, axis-aligned and closed) keep the identity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from funart.model.rules.facemap import FACES


@dataclass(frozen=True)
class RulesFrame:
    """Rotation by ``yaw`` (rad) about the vertical through ``centre`` (grid units) from the
    O-Voxel's grid to the rules' grid, and the candidate fronts there."""

    yaw: float = 0.0
    centre: tuple[float, float] = (0.0, 0.0)
    faces: tuple[str, ...] = ()
    coverage: tuple[tuple[str, float], ...] = ()
    """face -> share of its columns covered near its outer plane (diagnostics)"""

    def _rot(self, angle: float) -> np.ndarray:
        c, s = math.cos(angle), math.sin(angle)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def to_rules(self, grid: np.ndarray) -> np.ndarray:
        """(N, 3) O-Voxel grid points -> rules' grid points."""
        return self._about_centre(np.asarray(grid, dtype=np.float64), self.yaw)

    def from_rules(self, grid: np.ndarray) -> np.ndarray:
        """(N, 3) rules' grid points -> O-Voxel grid points."""
        return self._about_centre(np.asarray(grid, dtype=np.float64), -self.yaw)

    def direction_from_rules(self, d: np.ndarray) -> np.ndarray:
        return self._rot(-self.yaw) @ np.asarray(d, dtype=np.float64)

    def _about_centre(self, g: np.ndarray, angle: float) -> np.ndarray:
        if angle == 0.0:
            return g.copy()
        c = np.array([self.centre[0], self.centre[1], 0.0])
        return (g - c) @ self._rot(angle).T + c


def projection_sharpness(xy: np.ndarray) -> tuple[float, float]:
    """Per axis (x, y), the sum of squared counts of the coordinates in one-unit bins (high =
    planar boards aligned with that axis)."""
    out = []
    for k in range(2):
        b = np.floor(xy[:, k]).astype(np.int64)
        counts = np.bincount(b - b.min()).astype(np.float64)
        out.append(float(np.dot(counts, counts)))
    return out[0], out[1]


def fit_yaw(grid: np.ndarray, step_deg: float = 0.5) -> float:
    """The yaw (rad, within [-45, 45) deg) that aligns the cells' vertical boards with the grid
    axes (see the module docstring); 0 for fewer than 32 cells."""
    if len(grid) < 32:
        return 0.0
    xy = grid[:, :2] - grid[:, :2].mean(0)
    angles = np.deg2rad(np.arange(-45.0, 45.0, step_deg))
    sharp = []
    for a in angles:
        c, s = math.cos(a), math.sin(a)
        sharp.append(projection_sharpness(xy @ np.array([[c, s], [-s, c]])))
    per_axis = np.asarray(sharp)
    total = per_axis.sum(1)
    # prefer no rotation when it is as sharp (within 2 %): an axis-aligned object stays put
    zero = int(np.argmin(np.abs(angles)))
    pick = zero if total[zero] >= 0.98 * total.max() else int(np.argmax(total))
    both = np.log(per_axis / np.median(per_axis, axis=0)).sum(1)  # log of the product of relative sharpness
    best = int(np.argmax(both))
    if abs(angles[best] - angles[pick]) > math.radians(3.0) and both[best] - both[pick] > math.log(1.1):
        pick = best  # the sum followed one board that leaves the other axis blurred
    return float(angles[pick]) if pick != zero else 0.0


def face_coverage(grid: np.ndarray, face: str, band: float) -> float:
    """Share of the face's (u, v) columns holding a cell within ``band`` of its outer plane."""
    a_f, s_f, a_u, _, a_v = FACES[face]
    depth = s_f * grid[:, a_f]
    outer = np.percentile(depth, 98.0)
    near = depth >= outer - band
    cu = np.floor(grid[:, a_u]).astype(np.int64)
    cv = np.floor(grid[:, a_v]).astype(np.int64)
    W = cu.max() - cu.min() + 1
    H = cv.max() - cv.min() + 1
    cols = np.unique((cv[near] - cv.min()) * W + (cu[near] - cu.min()))
    return float(len(cols)) / float(W * H)


def fit_frame(grid: np.ndarray, faces: tuple[str, ...], step_deg: float = 0.5, band: float = 3.0, margin: float = 0.15) -> RulesFrame:
    """The rules' frame of a scanned object's cells (see the module docstring)."""
    grid = np.asarray(grid, dtype=np.float64)
    if len(grid) < 32:
        return RulesFrame(faces=faces)
    yaw = fit_yaw(grid, step_deg)
    centre = tuple(float(v) for v in grid[:, :2].mean(0))
    frame = RulesFrame(yaw, centre, faces)
    rotated = frame.to_rules(grid)
    opposite = {"-y": "+y", "+y": "-y", "-x": "+x", "+x": "-x"}
    cov = {f: face_coverage(rotated, f, band) for f in opposite}
    chosen = tuple(f for f in faces if cov[opposite[f]] - cov[f] < margin) or faces
    return RulesFrame(yaw, centre, chosen, tuple(sorted(cov.items())))


__all__ = ["RulesFrame", "face_coverage", "fit_frame", "fit_yaw", "projection_sharpness"]
