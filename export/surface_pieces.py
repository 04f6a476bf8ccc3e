"""Convex pieces that follow a surface: for meshes CoACD cannot take (open surfaces, soups).

``surface_pieces`` works on any triangle set (open, non-manifold, a soup, a closed solid): the
cells of a grid the surface crosses (and, for a closed solid, the cells inside it) are merged
into boxes of cells whose triangles face the same ways (``funart.export.voxels.merge_labelled``),
and each box gives the hull of its surface per facing direction (triangles clipped to the box).
So a panel along the axes gets exactly its own slab, an open drawer stays an open box and a
carcass stays hollow; a slanted panel becomes exact strips, a curved surface pieces within the
sagitta of one direction cone; no cavity is ever filled, not even a cell's share of an inside
corner. Deterministic: fixed sampling lattices, boxes in a fixed order.
"""

from __future__ import annotations

import numpy as np
import scipy.ndimage
import scipy.sparse
import scipy.sparse.csgraph
import trimesh

from funart.errors import ExportError
from funart.export.voxels import merge_labelled


def surface_points(triangles: np.ndarray, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points on (F, 3, 3) triangles no farther than about ``spacing_m`` apart, corners included.

    Each triangle gets the barycentric lattice of n = ceil(longest edge / spacing) steps.
    Returns ((P, 3) float64 points, (P,) int64 index of the triangle each lies on).
    """
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    steps = np.maximum(np.ceil(edges / spacing_m).astype(np.int64), 1)
    points, owner = [], []
    for n in np.unique(steps):
        idx = np.flatnonzero(steps == n)
        i, j = np.nonzero(np.add.outer(np.arange(n + 1), np.arange(n + 1)) <= n)
        w = np.stack([i, j, n - i - j], axis=1) / n  # (L, 3) barycentric weights
        points.append(np.einsum("lk,tkd->tld", w, tri[idx]).reshape(-1, 3))
        owner.append(np.repeat(idx, len(w)))
    return np.concatenate(points), np.concatenate(owner)


def clip_triangles(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each triangle clipped to its box: (P, 3, 3) triangles, (P, 3) box corners lo / hi.

    Sutherland-Hodgman against the six box planes, vectorised over the P pairs (a triangle
    clipped by six planes has at most 9 corners). Returns ((P, 9, 3) polygon corners, (P,) int
    corner count; 0 = the triangle misses the box).
    """
    K = 9
    P = len(tri)
    poly = np.zeros((P, K, 3))
    poly[:, :3] = tri
    count = np.full(P, 3)
    idx = np.arange(K)
    for axis in range(3):
        for bound, sign in ((lo[:, axis], 1.0), (hi[:, axis], -1.0)):
            valid = idx[None, :] < count[:, None]
            nxt = (idx[None, :] + 1) % np.maximum(count, 1)[:, None]
            d = sign * (poly[:, :, axis] - bound[:, None])
            d_next = np.take_along_axis(d, nxt, axis=1)
            p_next = np.take_along_axis(poly, nxt[:, :, None], axis=1)
            inside, inside_next = d >= 0, d_next >= 0
            cross = valid & (inside != inside_next)
            t = np.where(cross, d / np.where(cross, d - d_next, 1.0), 0.0)
            cut = poly + t[:, :, None] * (p_next - poly)
            cand = np.stack([poly, cut], axis=2).reshape(P, 2 * K, 3)
            keep = np.stack([valid & inside, cross], axis=2).reshape(P, 2 * K)
            order = np.argsort(~keep, axis=1, kind="stable")[:, :K]
            poly = np.take_along_axis(cand, order[:, :, None], axis=1)
            count = np.minimum(keep.sum(axis=1), K)
    return poly, count


_LINES = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 0], [1, 0, 1], [1, 0, -1], [0, 1, 1], [0, 1, -1],
                   [1, 1, 1], [1, 1, -1], [1, -1, 1], [1, -1, -1]], dtype=np.float64)
_LINES /= np.linalg.norm(_LINES, axis=1, keepdims=True)


def normal_lines(tri: np.ndarray) -> np.ndarray:
    """(F,) int index of the direction line (axes, face and body diagonals: 13 lines, a normal
    and its opposite on the same line) nearest to the normal of each (F, 3, 3) triangle."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return np.abs(n @ _LINES.T).argmax(axis=1)


def surface_pieces(mesh: trimesh.Trimesh, pitch_m: float, solid: bool = False, sheets: bool = True) -> list[np.ndarray]:
    """Convex pieces covering the surface of ``mesh`` (and its inside when ``solid``), as point sets.

    Each triangle faces along one of 13 direction lines (axes, face and body diagonals; a
    normal and its opposite alike). Per line, the cells of size ``pitch_m`` its triangles touch
    are merged into boxes (``merge_labelled``), and each connected sheet of that line's
    triangles in a box gives one piece: their corners clipped to the box (the hull is the
    piece). So the two faces of an open panel are two sheets (its inside is filled only when
    the mesh is ``solid``) and the two panels of a corner two pieces, never a hull across the
    corner's inside: exact for panels in any orientation, within the sagitta of one
    direction cone for curved surfaces, and no cavity is ever filled. For a ``solid`` mesh
    (closed, a volume) the cells inside it are added as boxes of whole cells: the cells the
    surface's cells enclose whose centre ``mesh.contains`` (a pocket sealed off by them but
    outside the surface is left out; one test decides for each region of cells the surface
    encloses, ``_inside_cells``). Returns one (N_i, 3) float64 point set per piece (mesh
    frame, m), in a fixed order; a flat piece is planar. ``sheets``: split a box's triangles
    into connected sheets (``_clipped_pieces``).
    """
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    if len(tri) == 0:
        raise ExportError("surface_pieces: the mesh has no faces")
    lines = normal_lines(tri)
    cell_tri, cells, origin, shape = _touched_cells(tri, pitch_m)
    out: list[np.ndarray] = []
    shell = np.zeros(shape, dtype=bool)
    for line in np.unique(lines):
        on = lines[cell_tri] == line
        grid = np.zeros(shape, dtype=np.int64)
        grid[cells[on, 0], cells[on, 1], cells[on, 2]] = 1
        shell |= grid.astype(bool)
        lo, hi, _ = merge_labelled(grid)
        box_of = np.empty(shape, dtype=np.int64)
        for b in range(len(lo)):
            box_of[lo[b, 0] : hi[b, 0], lo[b, 1] : hi[b, 1], lo[b, 2] : hi[b, 2]] = b
        box = box_of[cells[on, 0], cells[on, 1], cells[on, 2]]
        out.extend(_clipped_pieces(mesh, cell_tri[on], box, origin + lo * pitch_m, origin + hi * pitch_m, sheets))
    if solid:
        inside = _inside_cells(mesh, shell, origin, pitch_m)
        if len(inside):
            grid = np.zeros(shape, dtype=np.int64)
            grid[inside[:, 0], inside[:, 1], inside[:, 2]] = 1
            lo, hi, _ = merge_labelled(grid)
            offsets = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
            out.extend(np.where(offsets == 0, origin + a * pitch_m, origin + b * pitch_m) for a, b in zip(lo, hi))
    return out


REGION_SAMPLES = 5
"""cells of each enclosed region whose centre ``mesh.contains`` tests (the majority decides)"""


def _inside_cells(mesh: trimesh.Trimesh, shell: np.ndarray, origin: np.ndarray, pitch_m: float) -> np.ndarray:
    """(K, 3) cells inside a closed ``mesh``: of the cells the surface's cells (``shell``)
    enclose, those of the face-connected regions whose centres ``mesh.contains``. No triangle
    touches a region's cells, so the surface never passes between two of them and a region is
    wholly inside or outside: ``REGION_SAMPLES`` of its cells (the first in index order) decide
    for all of them, instead of a ray test per cell."""
    labels, n = scipy.ndimage.label(scipy.ndimage.binary_fill_holes(shell) & ~shell)
    if n == 0:
        return np.zeros((0, 3), dtype=np.int64)
    cells = np.argwhere(labels)
    region = labels[tuple(cells.T)]  # argwhere's cells are in index order
    order = np.argsort(region, kind="stable")
    starts = np.searchsorted(region[order], np.arange(1, n + 1))
    counts = np.bincount(region, minlength=n + 1)[1:]
    picks = np.concatenate([order[a : a + min(REGION_SAMPLES, c)] for a, c in zip(starts, counts)])
    votes = mesh.contains(origin + (cells[picks] + 0.5) * pitch_m)
    yes = np.bincount(region[picks], weights=votes, minlength=n + 1)[1:]
    tried = np.bincount(region[picks], minlength=n + 1)[1:]
    keep = np.flatnonzero(2 * yes > tried) + 1
    return cells[np.isin(region, keep)]


def _unique_ints(a: np.ndarray) -> np.ndarray:
    """Sorted unique values of an int array (a plain sort: numpy's hashing unique is several
    times slower on the millions of keys here)."""
    a = np.sort(a)
    return a[np.concatenate([[True], a[1:] != a[:-1]])] if len(a) else a


def _touched_cells(tri: np.ndarray, pitch_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int, int]]:
    """Every (triangle, cell) pair where the triangle touches the cell, plus the grid.

    Surface points no more than one cell apart (``surface_points``) leave no point of a
    triangle farther than half a cell from one of them, so the cells of the 8 corners of a cube
    of one cell around each point include every cell the triangle touches. The cells the
    points lie in are touched; the others (a cell the triangle only comes near: a frame's
    triangles near its opening) are kept only when the triangle clipped to them is not empty,
    so no cell of an opening is ever marked. Returns ((Q,) triangle index, (Q, 3) cell index,
    origin (3,) of cell [0, 0, 0] in m, grid shape); the grid has one empty layer on every side.
    """
    points, owner = surface_points(tri, pitch_m)
    origin = points.min(axis=0) - 1.5 * pitch_m
    shape = tuple(int(n) for n in np.floor((points.max(axis=0) - origin) / pitch_m + 0.5).astype(np.int64) + 2)
    offsets = (np.array(np.meshgrid([-0.5, 0.5], [-0.5, 0.5], [-0.5, 0.5], indexing="ij")).reshape(3, -1).T) * pitch_m
    n_cells = int(np.prod(shape))

    def keys(offset: np.ndarray) -> np.ndarray:  # (+1e-6: a point on a cell boundary goes up, whichever way rounding pushed it)
        ijk = np.floor((points + offset - origin) / pitch_m + 1e-6).astype(np.int64)
        return owner * n_cells + np.ravel_multi_index(ijk.T, shape)

    sure = _unique_ints(keys(np.zeros(3)))
    near = np.setdiff1d(_unique_ints(np.concatenate([keys(off) for off in offsets])), sure, assume_unique=True)
    t, flat = np.divmod(near, n_cells)
    lo = origin + np.stack(np.unravel_index(flat, shape), axis=1) * pitch_m
    # a triangle whose box misses the cell misses it: clip only the pairs whose boxes meet
    hit = np.all((tri[t].max(axis=1) >= lo) & (tri[t].min(axis=1) <= lo + pitch_m), axis=1)
    meet = np.flatnonzero(hit)
    for start in range(0, len(meet), 65536):
        sl = meet[start : start + 65536]
        _, count = clip_triangles(tri[t[sl]], lo[sl], lo[sl] + pitch_m)
        hit[sl] = count > 0
    tri_idx, flat = np.divmod(np.concatenate([sure, near[hit]]), n_cells)
    return tri_idx, np.stack(np.unravel_index(flat, shape), axis=1), origin, shape


def _clipped_pieces(mesh: trimesh.Trimesh, owner: np.ndarray, box: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray,
                    sheets: bool = True) -> list[np.ndarray]:
    """Per box and connected sheet, the corners of its triangles clipped to the box.

    ``owner`` / ``box`` (P,) are the triangle and the box of each (triangle, cell) pair; (B, 3)
    box corners in metres. The triangles of one box are split into sheets (connected through
    shared vertices), so two panels that face the same way and share a box (the floor and the
    ceiling of a drawer slot) stay two pieces instead of one hull across the slot. A triangle
    wholly inside its box gives its own vertices, only the others are clipped. A sheet whose
    triangles all miss the box (a cell a triangle only came near) gives no piece. Without
    ``sheets`` a box gives one piece (fewer pieces for wire-like surfaces, at the cost of hulls
    across what lies between their sheets).
    """
    faces = np.asarray(mesh.faces, dtype=np.int64)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    n_boxes, n_v = len(box_lo), len(vertices)
    t, b = np.divmod(_unique_ints(owner * n_boxes + box), n_boxes)  # (triangle, box) pairs
    # sheets: pairs of one box linked through the vertices they share (a pair-vertex graph)
    keys, key_index = np.unique((b[:, None] * n_v + faces[t]).reshape(-1), return_inverse=True)
    rows = np.repeat(np.arange(len(t)), 3)
    graph = scipy.sparse.coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, len(t) + key_index.reshape(-1))),
                                    shape=(len(t) + len(keys),) * 2)
    sheet = scipy.sparse.csgraph.connected_components(graph, directed=False)[1][: len(t)] if sheets else b
    tri = vertices[faces[t]]
    inside = np.all((tri >= box_lo[b][:, None, :]) & (tri <= box_hi[b][:, None, :]), axis=(1, 2))
    own = _unique_ints((sheet[inside][:, None] * n_v + faces[t[inside]]).reshape(-1))  # each vertex once per sheet
    corners, labels = [vertices[own % n_v]], [own // n_v]
    idx = np.flatnonzero(~inside)
    for start in range(0, len(idx), 65536):
        chunk = idx[start : start + 65536]
        poly, count = clip_triangles(tri[chunk], box_lo[b[chunk]], box_hi[b[chunk]])
        valid = np.arange(poly.shape[1])[None, :] < count[:, None]
        corners.append(poly[valid])
        labels.append(np.broadcast_to(sheet[chunk][:, None], valid.shape)[valid])
    corners_all, labels_all = np.concatenate(corners), np.concatenate(labels)
    if len(labels_all) == 0:
        return []
    order = np.argsort(labels_all, kind="stable")
    return np.split(corners_all[order], np.flatnonzero(np.diff(labels_all[order])) + 1)


def solid_boxes(mesh: trimesh.Trimesh, merge_m: float, max_cells: int = 1_000_000) -> list[np.ndarray] | None:
    """Boxes filling a closed solid exactly when its faces are axis-aligned, as (8, 3) corners.

    The grid whose planes are the distinct vertex coordinates of each axis (closer than
    ``merge_m`` taken as one) cuts an axis-aligned polyhedron into cells that are each wholly
    inside or outside it; the cells whose centre ``mesh.contains`` are merged into boxes
    (``merge_labelled``). Where faces are not axis-aligned a cell straddling one is kept or
    dropped by its centre (an error of at most that cell, which the vertex spacing there keeps
    small). Returns None when the grid would exceed ``max_cells`` (the caller then follows the
    surface instead).
    """
    axes = []
    for a in range(3):
        c = np.sort(np.asarray(mesh.vertices[:, a], dtype=np.float64))
        axes.append(c[np.concatenate([[True], np.diff(c) > merge_m])])
    if np.prod([len(c) - 1 for c in axes], dtype=np.float64) > max_cells or min(len(c) for c in axes) < 2:
        return None
    mids = [(c[1:] + c[:-1]) / 2 for c in axes]
    centres = np.stack(np.meshgrid(*mids, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = mesh.contains(centres).reshape(tuple(len(m) for m in mids))
    lo, hi, _ = merge_labelled(inside.astype(np.int64))
    offsets = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
    out = []
    for a, b in zip(lo, hi):
        box_lo = np.array([axes[k][a[k]] for k in range(3)])
        box_hi = np.array([axes[k][b[k]] for k in range(3)])
        out.append(np.where(offsets == 0, box_lo, box_hi))
    return out
