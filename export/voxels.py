"""Voxel sets -> convex boxes and meshes: the collision fallback and mask-only predicted parts.

A voxel set is ``centres: (N, 3) float64`` cell centres (object frame, m) on a regular grid of
cell size ``voxel_size_m``. Predicted parts may carry only a ``Grounding.mask`` with
``mask_domain == "ovoxel"``: (M,) indices into the owning object's O-Voxel cells. The O-Voxel
format itself lives in ``funart.ovoxel``; here the caller hands over the object's cells as an
:class:`ObjectVoxels` (centres + size), so this module does not depend on it.

``boxes_from_voxels`` is an exact convex decomposition of the cell union (greedy merging of
occupied cells into axis-aligned boxes), so mask-only parts need no CoACD run;
``mesh_from_voxels`` gives a watertight surface of the union for visual meshes and inertia.
``merge_boxes`` is also what ``funart.export.surface_pieces`` merges a mesh's surface cells with.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import trimesh

from funart.errors import ExportError
from funart.geometry import cell_centres

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ObjectVoxels:
    """The O-Voxel cells of one object: centres (N, 3) float64, object frame, m; cell size m."""

    centres: np.ndarray
    voxel_size_m: float

    def __post_init__(self) -> None:
        c = np.asarray(self.centres, dtype=np.float64)
        if c.ndim != 2 or c.shape[1] != 3 or not np.all(np.isfinite(c)):
            raise ExportError(f"ObjectVoxels.centres: expected a finite (N, 3) array, got shape {c.shape}")
        if not np.isfinite(self.voxel_size_m) or self.voxel_size_m <= 0:
            raise ExportError(f"ObjectVoxels.voxel_size_m: expected a positive number of metres, got {self.voxel_size_m!r}")
        object.__setattr__(self, "centres", c)

    @classmethod
    def from_ovoxel(cls, ov) -> "ObjectVoxels":
        """The cells of an O-Voxel (``funart.ovoxel.OVoxel``) in the frame its tau maps from: the
        object frame for a prediction's O-Voxel (``funart.pipeline.predict``)."""
        return cls(ov.canonical.inverse(cell_centres(ov.coords, ov.resolution)), ov.voxel_size_m)

    def select(self, mask: np.ndarray, where: str = "mask") -> np.ndarray:
        """(M, 3) centres of the cells indexed by ``mask`` ((M,) int); errors name ``where``."""
        mask = np.asarray(mask, dtype=np.int64)
        if mask.size and (mask.min() < 0 or mask.max() >= len(self.centres)):
            raise ExportError(f"{where}: index {int(mask.max())} out of range for {len(self.centres)} O-Voxel cells")
        return self.centres[mask]


def occupancy_grid(centres: np.ndarray, voxel_size_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Rasterise cell centres: returns (grid (X, Y, Z) bool, origin (3,) = centre of cell [0,0,0])."""
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    if len(centres) == 0:
        raise ExportError("voxels: no cells to rasterise")
    origin = centres.min(0)
    ijk = np.rint((centres - origin) / voxel_size_m).astype(np.int64)
    grid = np.zeros(ijk.max(0) + 1, dtype=bool)
    grid[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True
    return grid, origin


def merge_boxes(grid: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Decomposition of a boolean grid into disjoint boxes of occupied cells (``merge_labelled``).

    Returns [(lo (3,) int, hi (3,) int exclusive)] in cell indices; every occupied cell is in
    exactly one box.
    """
    lo, hi, _ = merge_labelled(np.asarray(grid, dtype=bool).astype(np.int64))
    return [(a, b) for a, b in zip(lo, hi)]


def merge_labelled(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Disjoint boxes of cells with the same non-zero label, by merging runs.

    labels: (X, Y, Z) int, 0 = empty. Cells are cut into runs of one label along x; runs with
    the same label and x-extent in consecutive rows (y) merge into rectangles, rectangles with
    the same label and x-y extent in consecutive layers (z) into boxes. Returns (lo (B, 3),
    hi (B, 3) exclusive, label (B,)) int64; every labelled cell is in exactly one box of its
    label. Vectorised: the cost grows with the number of runs.
    """
    lab = np.asarray(labels, dtype=np.int64).transpose(2, 1, 0)  # (z, y, x): rows along x
    pad = np.zeros((lab.shape[0], lab.shape[1], lab.shape[2] + 2), dtype=np.int64)
    pad[:, :, 1:-1] = lab
    cur, prev, nxt = pad[:, :, 1:-1], pad[:, :, :-2], pad[:, :, 2:]
    starts = np.argwhere((cur != 0) & (cur != prev))  # (k, j, i), sorted by k, j, i
    ends = np.argwhere((cur != 0) & (cur != nxt))
    if len(starts) == 0:
        empty = np.zeros((0, 3), dtype=np.int64)
        return empty, empty, np.zeros(0, dtype=np.int64)
    k, j, i0, i1 = starts[:, 0], starts[:, 1], starts[:, 2], ends[:, 2] + 1
    c = lab[k, j, i0]
    # runs -> rectangles: same (c, k, i0, i1), consecutive j
    order = np.lexsort((j, i1, i0, k, c))
    c, k, j, i0, i1 = c[order], k[order], j[order], i0[order], i1[order]
    new = np.ones(len(k), dtype=bool)
    new[1:] = (c[1:] != c[:-1]) | (k[1:] != k[:-1]) | (i0[1:] != i0[:-1]) | (i1[1:] != i1[:-1]) | (j[1:] != j[:-1] + 1)
    first = np.flatnonzero(new)
    last = np.append(first[1:], len(k)) - 1
    c, k, i0, i1, j0, j1 = c[first], k[first], i0[first], i1[first], j[first], j[last] + 1
    # rectangles -> boxes: same (c, i0, i1, j0, j1), consecutive k
    order = np.lexsort((k, j1, j0, i1, i0, c))
    c, k, i0, i1, j0, j1 = c[order], k[order], i0[order], i1[order], j0[order], j1[order]
    new = np.ones(len(k), dtype=bool)
    new[1:] = (c[1:] != c[:-1]) | (i0[1:] != i0[:-1]) | (i1[1:] != i1[:-1]) | (j0[1:] != j0[:-1]) | (j1[1:] != j1[:-1]) | (k[1:] != k[:-1] + 1)
    first = np.flatnonzero(new)
    last = np.append(first[1:], len(k)) - 1
    lo = np.stack([i0[first], j0[first], k[first]], axis=1)
    hi = np.stack([i1[first], j1[first], k[last] + 1], axis=1)
    return lo, hi, c[first]


def boxes_from_voxels(centres: np.ndarray, voxel_size_m: float) -> list[trimesh.Trimesh]:
    """The union of the cells as disjoint convex boxes (object frame, m): an exact decomposition."""
    grid, origin = occupancy_grid(centres, voxel_size_m)
    out = []
    for lo, hi in merge_boxes(grid):
        lo_m = origin + (lo - 0.5) * voxel_size_m
        hi_m = origin + (hi - 0.5) * voxel_size_m
        out.append(trimesh.creation.box(extents=hi_m - lo_m, transform=trimesh.transformations.translation_matrix((lo_m + hi_m) / 2)))
    return out


def mesh_from_voxels(centres: np.ndarray, voxel_size_m: float) -> trimesh.Trimesh:
    """The surface of the union of the cells (outer faces of the cubes), object frame, m.

    Watertight with outward normals, except where two cells touch only along an edge or corner.
    """
    grid, origin = occupancy_grid(centres, voxel_size_m)
    mesh = _cube_surface(np.pad(grid, 1))
    mesh.vertices = (mesh.vertices - 1.0) * voxel_size_m + origin
    return mesh


def _cube_surface(grid: np.ndarray) -> trimesh.Trimesh:
    """Boundary quads between occupied and empty cells of ``grid`` (index space, cell centres at
    integer coordinates; ``grid`` must have an empty border), as triangles with outward normals."""
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    # unit-cube corner offsets of the face whose outward normal is +axis / -axis
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for sign in (1, -1):
            shifted = np.roll(grid, -sign, axis=axis)
            face_cells = np.argwhere(grid & ~shifted)
            if len(face_cells) == 0:
                continue
            base = face_cells.astype(np.float64)
            base[:, axis] += 0.5 * sign
            corners = []
            for du, dv in ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)):
                c = base.copy()
                c[:, u] += du
                c[:, v] += dv
                corners.append(c)
            quad = np.stack(corners, axis=1)  # (F, 4, 3)
            n0 = sum(len(x) for x in verts)
            idx = n0 + np.arange(len(quad) * 4).reshape(-1, 4)
            tri = np.concatenate([idx[:, [0, 1, 2]], idx[:, [0, 2, 3]]]) if sign > 0 else np.concatenate([idx[:, [0, 2, 1]], idx[:, [0, 3, 2]]])
            verts.append(quad.reshape(-1, 3))
            faces.append(tri)
    mesh = trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=True)
    mesh.merge_vertices()
    return mesh
