"""Face maps of an O-Voxel: the object seen orthographically from one axis direction, as 2D grids.

The O-Voxel's grid axes are the axes of its metric frame (``Canonicalization`` only shifts and
scales), so looking along an axis direction ``f`` (the face's outward normal: -y for the front
of a procedural object) every cell falls into a column (u, v) of the face's image plane:

- u = the horizontal axis with u = z x f (the viewer's right), v = z (up); for a top face
  (f = +z) u = x, v = y.
- depth of a cell = its dual vertex's coordinate along f in grid units (larger = nearer the
  viewer); ``front[v, u]`` = the largest depth in the column (NaN where the column is empty).
- ``inplane[v, u]``: a cell of the column's front band (within ``band`` grid units of its front,
  one more for faces looking along +x / +y / +z, see ``face_map``) has an edge-crossing flag
  along u or v: the surface turns into the face there (gaps between panels, grooves, the
  silhouette). TRELLIS.2's flags record crossings at voxel resolution, so a
  2 mm gap between two doors shows up at R = 64 (1.7 cm cells) as a line of such columns.
- ``behind[v, u]``: some 4-neighbour's front is nearer by more than ``step`` grid units (the far
  side of a depth step: the edge of an overlay door, around a protruding handle).

Everything is in grid units (one cell = 1); ``FaceMap.to_metric`` maps back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# face direction name -> (axis of f, sign of f, axis of u, sign of u, axis of v)
FACES: dict[str, tuple[int, int, int, int, int]] = {
    "-y": (1, -1, 0, +1, 2),
    "+y": (1, +1, 0, -1, 2),
    "-x": (0, -1, 1, -1, 2),
    "+x": (0, +1, 1, +1, 2),
    "+z": (2, +1, 0, +1, 1),
}


def axis_vector(axis: int, sign: int) -> np.ndarray:
    v = np.zeros(3)
    v[axis] = sign
    return v


@dataclass(frozen=True, eq=False)
class FaceMap:
    """One face of an O-Voxel (see the module docstring). Images are (H, W) = (v, u)."""

    face: str
    front: np.ndarray
    inplane: np.ndarray
    behind: np.ndarray
    cell_u: np.ndarray
    """(N,) int column u of every cell (0-based in this image)."""
    cell_v: np.ndarray
    cell_depth: np.ndarray
    """(N,) float depth of every cell along f (grid units)."""
    u_offset: int
    v_offset: int
    resolution: int

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.front)

    def vectors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit (f, u, v) in the O-Voxel's metric frame."""
        a_f, s_f, a_u, s_u, a_v = FACES[self.face]
        return axis_vector(a_f, s_f), axis_vector(a_u, s_u), axis_vector(a_v, 1)

    def grid_point(self, u: float, v: float, depth: float) -> np.ndarray:
        """Image coordinates (column units, continuous; column c spans [c, c + 1)) and depth ->
        a point in grid units of the O-Voxel."""
        a_f, s_f, a_u, s_u, a_v = FACES[self.face]
        g = np.zeros(3)
        g[a_f] = s_f * depth
        g[a_u] = s_u * (u + self.u_offset)  # flipped axes: column c covers u' = -g in [c, c + 1) + offset
        g[a_v] = v + self.v_offset
        return g


def face_map(coords: np.ndarray, grid_pos: np.ndarray, flags: np.ndarray, resolution: int, face: str, band: float = 1.0, step: float = 0.6) -> FaceMap:
    """Build the face map of one face.

    coords: (N, 3) int cells; grid_pos: (N, 3) float dual vertices in grid units (coords +
    vertices); flags: (N, 3) bool. band / step in grid units (see the module docstring).
    """
    a_f, s_f, a_u, s_u, a_v = FACES[face]
    cu_raw = s_u * coords[:, a_u].astype(np.int64) - (1 if s_u < 0 else 0)
    cv_raw = coords[:, a_v].astype(np.int64)
    u_off, v_off = int(cu_raw.min()) if len(coords) else 0, int(cv_raw.min()) if len(coords) else 0
    cu, cv = cu_raw - u_off, cv_raw - v_off
    W = int(cu.max()) + 1 if len(coords) else 1
    H = int(cv.max()) + 1 if len(coords) else 1
    depth = s_f * grid_pos[:, a_f]
    front = np.full((H, W), -np.inf)
    np.maximum.at(front, (cv, cu), depth)
    # a flag sits on the cell's MAX-corner edges: looking along -a (s_f < 0) the cell holding a
    # crossing at a lattice plane is in front of it, along +a it is the cell behind it
    in_band = depth >= front[cv, cu] - band - (1.0 if s_f > 0 else 0.0)
    turn = in_band & (flags[:, a_u] | flags[:, a_v])
    inplane = np.zeros((H, W), dtype=bool)
    inplane[cv[turn], cu[turn]] = True
    front = np.where(np.isfinite(front), front, np.nan)
    return FaceMap(face, front, inplane, behind_steps(front, step), cu, cv, depth, u_off, v_off, resolution)


def behind_steps(front: np.ndarray, step: float) -> np.ndarray:
    """(H, W) bool: columns with a 4-neighbour whose front is nearer by more than ``step``."""
    H, W = front.shape
    behind = np.zeros((H, W), dtype=bool)
    padded = np.pad(front, 1, constant_values=np.nan)
    for dv, du in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        nb = padded[1 + dv : 1 + dv + H, 1 + du : 1 + du + W]
        with np.errstate(invalid="ignore"):
            behind |= np.nan_to_num(nb - front, nan=-np.inf) > step
    return behind & np.isfinite(front)


def denoised(fm: FaceMap, step: float, keep_protrusions: float | None = None, keep_window: int = 3) -> FaceMap:
    """A face map for noisy reconstructions (TSDF-route O-Voxels, whose crossing flags turn at
    every bump of the fused surface): in-plane flags dropped, the front depth median-filtered
    over 3 x 3 columns (empty columns ignored), depth steps recomputed on it. With
    ``keep_protrusions`` (grid units), columns whose raw front stands more than that in front of
    the surface around them keep their raw depth (handles survive the filter). The surface they
    are measured against is the median over ``keep_window`` columns: a knob 2-3 columns across
    lifts its own 3 x 3 median, so against that its edge columns fall under the level and the
    ring of step columns that makes it a hole in its panel opens."""
    from dataclasses import replace

    from scipy import ndimage

    filled = np.where(np.isfinite(fm.front), fm.front, -1e9)
    med = ndimage.median_filter(filled, size=3, mode="nearest")
    front = np.where(np.isfinite(fm.front) & (med > -1e8), med, np.where(np.isfinite(fm.front), fm.front, np.nan))
    if keep_protrusions is not None:  # handles: columns standing that far in front of the filtered surface stay
        around = front if keep_window == 3 else np.where(np.isfinite(fm.front), ndimage.median_filter(filled, size=keep_window, mode="nearest"), np.nan)
        with np.errstate(invalid="ignore"):
            stand = np.isfinite(fm.front) & (around > -1e8) & (fm.front - around > keep_protrusions)
        front = np.where(stand, fm.front, front)
    return replace(fm, front=front, inplane=np.zeros_like(fm.inplane), behind=behind_steps(front, step))


__all__ = ["FACES", "FaceMap", "axis_vector", "behind_steps", "denoised", "face_map"]
