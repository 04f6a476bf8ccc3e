"""Mesh -> O-Voxel: a vectorised numpy re-implementation of TRELLIS.2's QEF converter.

Follows ``o_voxel.convert.mesh_to_flexible_dual_grid`` (CPU C++, ``flexible_dual_grid.cpp``) as
the TRELLIS.2 data toolkit calls it (face_weight 1, boundary_weight 0.2, regularization 1e-2,
aabb = the canonical cube, grid_size = R). All work is in grid units (canonical * R + R/2), which
leaves every minimiser unchanged because each QEF term is a squared length.

1. Intersections: every triangle is scan-converted against the grid lines of each axis a (the
   lines through the interior lattice points (g_b, g_c), 1 <= g <= R-1, of the two other axes).
   A hit at height t activates the 4 cells (floor t, g_b - 1 + {0, 1}, g_c - 1 + {0, 1}), adds the
   hit point to their running mean and the triangle's plane quadric to their QEF, and sets flag a
   on the cell (floor t, g_b - 1, g_c - 1) (the edge is that cell's max corner in b and c).
   Points on a triangle edge are assigned by a top-left rule with exactly antisymmetric edge
   functions, so a closed mesh is hit an even number of times along every line.
2. Face quadrics: each triangle's plane quadric (x face_weight) is added to every ACTIVE cell the
   triangle overlaps (the reference's plane + three 2-D projection overlap test).
3. Boundary edges (edges used by one face, by vertex index as given): a line quadric
   (x boundary_weight) on every active cell the segment passes through.
4. Regulariser: regularization_weight * count * |x - mean|^2.
5. Solve the 3x3 system; if the solution leaves the cell, take the lowest-error feasible point
   among the 6 face-, 12 edge- and 8 corner-constrained minimisers (as the reference), so the dual
   vertex always stays in its cell.

FunArt addition: ``outward_positive`` from the sign of the hitting faces' normals along a
(majority over the hits on that edge; ties -> True). Meaningless for inconsistently wound meshes.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import trimesh

from funart.config_checks import require_finite_non_negative, require_integers
from funart.errors import InputError
from funart.geometry import Canonicalization
from funart.ovoxel.format import TRELLIS_MARGIN, OVoxel
from funart.ovoxel.grid import decode, encode, in_range, lookup, other_axes

log = logging.getLogger(__name__)

# Upper-triangle entries of a symmetric 4x4 quadric, stored as 10 numbers.
_QI = np.array([0, 0, 0, 0, 1, 1, 1, 2, 2, 3])
_QJ = np.array([0, 1, 2, 3, 1, 2, 3, 2, 3, 3])


@dataclass(frozen=True)
class MeshToOVoxelConfig:
    """Settings of the QEF converter (defaults = the TRELLIS.2 data toolkit's call).

    resolution: grid R over the canonical cube. face_weight: scale of the face-overlap quadrics
    (the reference only switches them on or off, i.e. 1.0). boundary_weight: scale of boundary
    line quadrics. regularization_weight: weight of count * |x - mean|^2.
    chunk: candidate (triangle, lattice point / cell) pairs per vectorised batch (memory bound).
    """

    resolution: int = 256
    face_weight: float = 1.0
    boundary_weight: float = 0.2
    regularization_weight: float = 1e-2
    chunk: int = 2_000_000

    def __post_init__(self) -> None:
        require_integers(self, 2, "resolution")
        require_finite_non_negative(self, "face_weight", "boundary_weight", "regularization_weight")
        require_integers(self, 1000, "chunk")


# -- small vectorised geometry ----------------------------------------------------------------------
def _quadric10(plane: np.ndarray) -> np.ndarray:
    """(F, 4) planes -> (F, 10) upper entries of plane plane^T."""
    return plane[:, _QI] * plane[:, _QJ]


def _full4(q10: np.ndarray) -> np.ndarray:
    """(N, 10) -> (N, 4, 4) symmetric matrices."""
    Q = np.zeros((len(q10), 4, 4))
    Q[:, _QI, _QJ] = q10
    Q[:, _QJ, _QI] = q10
    return Q


def _edge_function(u: np.ndarray, v: np.ndarray, p: np.ndarray) -> np.ndarray:
    """cross(v - u, p - u) for (K, 2) arrays, computed from the lexicographically smaller endpoint
    so that the edge (v, u) gives exactly the negated value (robust shared-edge ownership)."""
    swap = (u[:, 0] > v[:, 0]) | ((u[:, 0] == v[:, 0]) & (u[:, 1] > v[:, 1]))
    lo = np.where(swap[:, None], v, u)
    hi = np.where(swap[:, None], u, v)
    e = (hi[:, 0] - lo[:, 0]) * (p[:, 1] - lo[:, 1]) - (hi[:, 1] - lo[:, 1]) * (p[:, 0] - lo[:, 0])
    return np.where(swap, -e, e)


def _top_left(d: np.ndarray) -> np.ndarray:
    """Tie rule for points exactly on an edge of direction d (K, 2): exactly one of d, -d owns them."""
    return (d[:, 1] > 0) | ((d[:, 1] == 0) & (d[:, 0] < 0))


def _expand(counts: np.ndarray, chunk: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Yield (item, local) index pairs enumerating range(counts[i]) for every item, in batches."""
    counts = np.asarray(counts, dtype=np.int64)
    items = np.nonzero(counts > 0)[0]
    if len(items) == 0:
        return
    csum = np.cumsum(counts[items])
    start = 0
    while start < len(items):
        base = csum[start - 1] if start else 0
        stop = int(np.searchsorted(csum, base + chunk, side="right"))
        stop = max(stop, start + 1)
        sel = items[start:stop]
        c = counts[sel]
        item = np.repeat(sel, c)
        offsets = np.cumsum(c) - c
        local = np.arange(int(c.sum()), dtype=np.int64) - np.repeat(offsets, c)
        yield item, local
        start = stop


# -- 1. intersections -----------------------------------------------------------------------------
@dataclass
class _Hits:
    tri: np.ndarray  # (H,) triangle index
    axis: np.ndarray  # (H,) line axis a
    cell: np.ndarray  # (H, 3) the flagged cell (floor t, g_b - 1, g_c - 1) in axis order
    point: np.ndarray  # (H, 3) hit point, grid units


def _intersections(T: np.ndarray, R: int, chunk: int) -> _Hits:
    """Scan-convert (F, 3, 3) triangles (grid units) against the interior grid lines of each axis."""
    out_tri, out_axis, out_cell, out_point = [], [], [], []
    for a in range(3):
        b, c = other_axes(a)
        q = T[:, :, [b, c]]  # [F, 3 vertices, 2]
        area2 = (q[:, 1, 0] - q[:, 0, 0]) * (q[:, 2, 1] - q[:, 0, 1]) - (q[:, 1, 1] - q[:, 0, 1]) * (q[:, 2, 0] - q[:, 0, 0])
        sign = np.sign(area2)
        lo = np.maximum(np.ceil(q.min(axis=1)).astype(np.int64), 1)
        hi = np.minimum(np.floor(q.max(axis=1)).astype(np.int64), R - 1)
        n = np.maximum(hi - lo + 1, 0)  # [F, 2]
        counts = np.where(sign != 0, n[:, 0] * n[:, 1], 0)
        for tri, local in _expand(counts, chunk):
            gb = lo[tri, 0] + local // n[tri, 1]
            gc = lo[tri, 1] + local % n[tri, 1]
            p = np.stack([gb, gc], axis=1).astype(np.float64)
            q0, q1, q2 = q[tri, 0], q[tri, 1], q[tri, 2]
            s = sign[tri]
            E = [s * _edge_function(q1, q2, p), s * _edge_function(q2, q0, p), s * _edge_function(q0, q1, p)]
            dirs = [(q2 - q1), (q0 - q2), (q1 - q0)]
            inside = np.ones(len(tri), dtype=bool)
            for e, d in zip(E, dirs):
                inside &= (e > 0) | ((e == 0) & _top_left(d * s[:, None]))
            if not inside.any():
                continue
            tri, gb, gc = tri[inside], gb[inside], gc[inside]
            e0, e1, e2 = (e[inside] for e in E)
            ta = T[tri, :, a]
            t = (e0 * ta[:, 0] + e1 * ta[:, 1] + e2 * ta[:, 2]) / (e0 + e1 + e2)
            k = np.floor(t).astype(np.int64)
            ok = (k >= 0) & (k < R)
            tri, gb, gc, t, k = tri[ok], gb[ok], gc[ok], t[ok], k[ok]
            cell = np.empty((len(tri), 3), dtype=np.int64)
            cell[:, a], cell[:, b], cell[:, c] = k, gb - 1, gc - 1
            point = np.empty((len(tri), 3), dtype=np.float64)
            point[:, a], point[:, b], point[:, c] = t, gb, gc
            out_tri.append(tri)
            out_axis.append(np.full(len(tri), a, dtype=np.int64))
            out_cell.append(cell)
            out_point.append(point)
    if not out_tri:
        return _Hits(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3), np.int64), np.zeros((0, 3)))
    return _Hits(np.concatenate(out_tri), np.concatenate(out_axis), np.concatenate(out_cell), np.concatenate(out_point))


# -- 2. face overlaps -----------------------------------------------------------------------------
def _triangle_box_overlap(v: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(K,) bool: triangle (K, 3, 3) overlaps the unit cell with min corner p (K, 3) (closed sets).

    The plane test plus the three 2-D projection edge tests of the reference converter.
    """
    v0, v1, v2 = v[:, 0], v[:, 1], v[:, 2]
    e = [v1 - v0, v2 - v1, v0 - v2]
    starts = [v0, v1, v2]
    n = np.cross(e[0], e[1])
    cnr = (n > 0).astype(np.float64)
    d1 = np.sum(n * (cnr - v0), axis=1)
    d2 = np.sum(n * ((1.0 - cnr) - v0), axis=1)
    np_ = np.sum(n * p, axis=1)
    ok = (np_ + d1) * (np_ + d2) <= 0
    # Projections: (normal component deciding the winding, first axis, second axis).
    for w, i, j in ((2, 0, 1), (0, 1, 2), (1, 2, 0)):
        mul = np.where(n[:, w] < 0, -1.0, 1.0)
        for ek, vk in zip(e, starts):
            ne_i = -mul * ek[:, j]
            ne_j = mul * ek[:, i]
            de = -(ne_i * vk[:, i] + ne_j * vk[:, j]) + np.maximum(ne_i, 0) + np.maximum(ne_j, 0)
            ok &= ne_i * p[:, i] + ne_j * p[:, j] + de >= 0
    return ok


def _face_overlaps(T: np.ndarray, normals: np.ndarray, valid: np.ndarray, active: np.ndarray, R: int, chunk: int):
    """(tri, row) pairs: triangle overlaps active cell ``row`` (rows index ascending ``active`` keys).

    Candidates per triangle: for each column of cells along its dominant normal axis inside its
    bbox, the cells the triangle's plane spans over that column (at most a few).
    """
    w_axis = np.argmax(np.abs(normals), axis=1)
    lo_cell = np.floor(T.min(axis=1)).astype(np.int64)
    hi_cell = np.floor(T.max(axis=1)).astype(np.int64)
    lo_cell = np.clip(lo_cell, 0, R - 1)
    hi_cell = np.clip(hi_cell, 0, R - 1)
    out_tri, out_row = [], []
    for w in range(3):
        u, v = other_axes(w)
        sel = np.nonzero(valid & (w_axis == w))[0]
        if len(sel) == 0:
            continue
        nu = hi_cell[sel, u] - lo_cell[sel, u] + 1
        nv = hi_cell[sel, v] - lo_cell[sel, v] + 1
        for idx, local in _expand(nu * nv, max(chunk // 4, 1)):
            tri = sel[idx]
            iu = lo_cell[tri, u] + local // nv[idx]
            iv = lo_cell[tri, v] + local % nv[idx]
            nrm = normals[tri]
            dpl = -np.sum(nrm * T[tri, 0], axis=1)
            # Plane height w over the 4 corners of the column's square.
            hs = []
            for du in (0, 1):
                for dv in (0, 1):
                    hs.append(-(dpl + nrm[:, u] * (iu + du) + nrm[:, v] * (iv + dv)) / nrm[:, w])
            hs = np.stack(hs, axis=1)
            wlo = np.maximum(hs.min(axis=1), T[tri, :, w].min(axis=1))
            whi = np.minimum(hs.max(axis=1), T[tri, :, w].max(axis=1))
            k0 = np.clip(np.floor(wlo).astype(np.int64), lo_cell[tri, w], hi_cell[tri, w])
            k1 = np.clip(np.floor(whi).astype(np.int64), lo_cell[tri, w], hi_cell[tri, w])
            nk = np.where(whi >= wlo, k1 - k0 + 1, 0)
            for j, kl in _expand(nk, chunk):
                cell = np.empty((len(j), 3), dtype=np.int64)
                cell[:, w], cell[:, u], cell[:, v] = k0[j] + kl, iu[j], iv[j]
                row = lookup(active, encode(cell, R))
                keep = row >= 0
                if not keep.any():
                    continue
                t_k, cell, row = tri[j][keep], cell[keep], row[keep]
                ok = _triangle_box_overlap(T[t_k], cell.astype(np.float64))
                out_tri.append(t_k[ok])
                out_row.append(row[ok])
    if not out_tri:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(out_tri), np.concatenate(out_row)


# -- 3. boundary edges ----------------------------------------------------------------------------
def _boundary_segments(faces: np.ndarray) -> np.ndarray:
    """(B, 2) vertex index pairs of edges used by exactly one face (by index, as the reference)."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    return uniq[counts == 1]


def _segment_cells(p0: np.ndarray, p1: np.ndarray, chunk: int) -> tuple[np.ndarray, np.ndarray]:
    """(seg, cell (K, 3)) every unit cell each segment (grid units) passes through."""
    d = p1 - p0
    f0 = np.floor(p0).astype(np.int64)
    f1 = np.floor(p1).astype(np.int64)
    ncross = np.abs(f1 - f0)  # [S, 3] grid planes crossed per axis
    seg_l, t_l = [np.arange(len(p0)), np.arange(len(p0))], [np.zeros(len(p0)), np.ones(len(p0))]
    for a in range(3):
        for s, k in _expand(ncross[:, a], chunk):
            plane = np.where(d[s, a] > 0, f0[s, a] + 1 + k, f0[s, a] - k)
            seg_l.append(s)
            t_l.append((plane - p0[s, a]) / d[s, a])
    seg = np.concatenate(seg_l)
    t = np.concatenate(t_l)
    order = np.lexsort((t, seg))
    seg, t = seg[order], t[order]
    same = seg[1:] == seg[:-1]
    tm = 0.5 * (t[1:] + t[:-1])[same]
    sm = seg[1:][same]
    cells = np.floor(p0[sm] + tm[:, None] * d[sm]).astype(np.int64)
    return sm, cells


def _line_quadric10(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """(S, 10) quadrics of squared distance to the lines through p0, p1."""
    d = p1 - p0
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    A = np.eye(3)[None] - d[:, :, None] * d[:, None, :]
    b = -np.einsum("sij,sj->si", A, p0)
    c = np.einsum("si,si->s", p0, -b)
    Q = np.zeros((len(p0), 4, 4))
    Q[:, :3, :3] = A
    Q[:, :3, 3] = b
    Q[:, 3, :3] = b
    Q[:, 3, 3] = c
    return Q[:, _QI, _QJ]


# -- 5. QEF solve ---------------------------------------------------------------------------------
def _solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched A x = b (A (N, k, k), b (N, k)); pseudo-inverse for (near-)singular systems."""
    x = np.full(b.shape, np.nan)
    if len(A) == 0:
        return x
    # Relative determinant as a cheap singularity test (A is symmetric, k <= 3).
    k = A.shape[-1]
    scale = np.maximum(np.abs(A).max(axis=(1, 2)), 1e-300)
    det = np.linalg.det(A / scale[:, None, None])
    good = np.isfinite(det) & (np.abs(det) > 1e-12 * k)
    if good.any():
        x[good] = np.linalg.solve(A[good], b[good][..., None])[..., 0]
    if (~good).any():
        x[~good] = np.einsum("nij,nj->ni", np.linalg.pinv(A[~good]), b[~good])
    return x


def _qef_error(Q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(N, C) errors [p, 1]^T Q [p, 1] for candidates p (N, C, 3), Q (N, 4, 4)."""
    h = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], axis=-1)
    return np.einsum("nci,nij,ncj->nc", h, Q, h)


def _solve_qef_in_cells(Q: np.ndarray, lo: np.ndarray) -> np.ndarray:
    """Minimise [x,1]^T Q [x,1] over x in the cell [lo, lo + 1] (grid units) as the reference does."""
    x = _solve(Q[:, :3, :3], -Q[:, :3, 3])
    hi = lo + 1.0
    outside = ~np.all(np.isfinite(x) & (x >= lo) & (x <= hi), axis=1)
    if not outside.any():
        return x
    Qo, lo_o, hi_o = Q[outside], lo[outside], hi[outside]
    m = len(Qo)
    cands, feas = [], []
    bounds = np.stack([lo_o, hi_o], axis=1)  # [M, 2, 3]
    # One coordinate fixed on a face (6 candidates).
    for f in range(3):
        a1, a2 = other_axes(f)
        A2 = Qo[:, [a1, a2]][:, :, [a1, a2]]
        for side in (0, 1):
            val = bounds[:, side, f]
            rhs = -(Qo[:, [a1, a2], f] * val[:, None] + Qo[:, [a1, a2], 3])
            y = _solve(A2, rhs)
            p = np.empty((m, 3))
            p[:, f], p[:, a1], p[:, a2] = val, y[:, 0], y[:, 1]
            ok = np.all(np.isfinite(y), axis=1)
            ok &= (y[:, 0] >= lo_o[:, a1]) & (y[:, 0] <= hi_o[:, a1]) & (y[:, 1] >= lo_o[:, a2]) & (y[:, 1] <= hi_o[:, a2])
            cands.append(p)
            feas.append(ok)
    # Two coordinates fixed on an edge (12 candidates).
    for f in range(3):
        a1, a2 = other_axes(f)
        qff = Qo[:, f, f]
        for s1 in (0, 1):
            for s2 in (0, 1):
                u, w = bounds[:, s1, a1], bounds[:, s2, a2]
                with np.errstate(divide="ignore", invalid="ignore"):
                    y = -(Qo[:, f, a1] * u + Qo[:, f, a2] * w + Qo[:, f, 3]) / qff
                p = np.empty((m, 3))
                p[:, f], p[:, a1], p[:, a2] = y, u, w
                cands.append(p)
                feas.append(np.isfinite(y) & (y >= lo_o[:, f]) & (y <= hi_o[:, f]))
    # The 8 corners (always feasible).
    for i in range(8):
        p = np.stack([bounds[:, (i >> k) & 1, k] for k in range(3)], axis=1)
        cands.append(p)
        feas.append(np.ones(m, dtype=bool))
    P = np.stack(cands, axis=1)  # [M, 26, 3]
    F = np.stack(feas, axis=1)
    P = np.where(F[..., None], P, 0.0)
    err = np.where(F, _qef_error(Qo, P), np.inf)
    best = np.argmin(err, axis=1)
    x = x.copy()
    x[outside] = P[np.arange(m), best]
    return x


# -- the converter --------------------------------------------------------------------------------
def mesh_to_ovoxel(
    mesh: trimesh.Trimesh,
    canonical: Canonicalization | None = None,
    config: MeshToOVoxelConfig = MeshToOVoxelConfig(),
) -> OVoxel:
    """Convert a triangle mesh (metric frame, m) into an O-Voxel at ``config.resolution``.

    canonical: metric -> canonical cube; default fitted to the mesh vertices with TRELLIS.2's
    0.99999 margin (centre = bbox centre, scale = 0.99999 / largest side). Geometry outside the
    cube is cut off. Returns rows in lexicographic (x, y, z) order, with ``outward_positive``.
    """
    t_start = time.perf_counter()
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"mesh_to_ovoxel: expected a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise InputError("mesh_to_ovoxel: the mesh has no faces")
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if not np.all(np.isfinite(verts)):
        raise InputError("mesh_to_ovoxel: the mesh has non-finite vertices")
    if canonical is None:
        canonical = Canonicalization.from_points(verts, margin=TRELLIS_MARGIN)
    R = config.resolution
    G = (canonical.forward(verts) + 0.5) * R  # grid units
    T = G[faces]  # [F, 3, 3]
    normals = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 1])
    norm = np.linalg.norm(normals, axis=1)
    valid = norm > 1e-12 * max(1.0, float(np.abs(G).max()) ** 2)
    unit = np.where(valid[:, None], normals / np.where(valid, norm, 1.0)[:, None], 0.0)
    plane = np.concatenate([unit, -np.sum(unit * T[:, 0], axis=1, keepdims=True)], axis=1)
    q10 = _quadric10(plane)  # zero rows for degenerate triangles

    # 1. intersections -> active cells, means, counts, intersection quadrics, flags.
    hits = _intersections(T, R, config.chunk)
    H = len(hits.tri)
    if H == 0:
        log.warning("mesh_to_ovoxel: no grid line crosses the mesh at R=%d (mesh too small or flat?)", R)
        return OVoxel(np.zeros((0, 3), np.int32), np.zeros((0, 3), np.float32), np.zeros((0, 3), bool), R, canonical,
                      np.zeros((0, 3), bool))
    cells4 = np.empty((H, 4, 3), dtype=np.int64)
    for k, (db, dc) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):
        cells4[:, k] = hits.cell
        for ax, delta in ((0, db), (1, dc)):
            # add delta along the axis b (ax=0) or c (ax=1) of each hit's line axis
            target = (hits.axis + 1 + ax) % 3
            cells4[np.arange(H), k, target] += delta
    keys4 = encode(cells4.reshape(-1, 3), R)
    active, inverse = np.unique(keys4, return_inverse=True)
    N = len(active)
    count = np.bincount(inverse, minlength=N).astype(np.float64)
    point4 = np.repeat(hits.point, 4, axis=0)
    mean = np.stack([np.bincount(inverse, weights=point4[:, k], minlength=N) for k in range(3)], axis=1) / count[:, None]
    tri4 = np.repeat(hits.tri, 4)
    inc = sp.csr_matrix((np.ones(4 * H), (inverse, tri4)), shape=(N, len(faces)))
    Q10 = inc @ q10

    flag_rows = inverse.reshape(H, 4)[:, 0]
    flags = np.zeros((N, 3), dtype=bool)
    flags[flag_rows, hits.axis] = True
    vote = np.zeros((N, 3))
    np.add.at(vote, (flag_rows, hits.axis), np.sign(unit[hits.tri, hits.axis]))
    outward = flags & (vote >= 0)

    # 2. face quadrics on overlapped active cells.
    if config.face_weight > 0:
        ftri, frow = _face_overlaps(T, unit, valid, active, R, config.chunk)
        if len(ftri):
            inc = sp.csr_matrix((np.full(len(ftri), config.face_weight), (frow, ftri)), shape=(N, len(faces)))
            Q10 = Q10 + inc @ q10

    # 3. boundary line quadrics.
    n_boundary = 0
    if config.boundary_weight > 0:
        seg = _boundary_segments(faces)
        if len(seg):
            p0, p1 = G[seg[:, 0]], G[seg[:, 1]]
            keep = np.linalg.norm(p1 - p0, axis=1) >= 1e-6 * R  # the reference skips < 1e-6 (canonical units)
            p0, p1 = p0[keep], p1[keep]
            n_boundary = len(p0)
            if n_boundary:
                s_idx, s_cells = _segment_cells(p0, p1, config.chunk)
                ok = in_range(s_cells, R)
                s_idx, s_cells = s_idx[ok], s_cells[ok]
                row = lookup(active, encode(s_cells, R))
                hit = row >= 0
                # one contribution per (segment, cell)
                pairs = np.unique(np.stack([s_idx[hit], row[hit]], axis=1), axis=0)
                if len(pairs):
                    lq = _line_quadric10(p0, p1)
                    inc = sp.csr_matrix((np.full(len(pairs), config.boundary_weight), (pairs[:, 1], pairs[:, 0])),
                                        shape=(N, n_boundary))
                    Q10 = Q10 + inc @ lq

    # 4. regulariser and 5. constrained solve.
    Q = _full4(np.asarray(Q10))
    if config.regularization_weight > 0:
        wr = config.regularization_weight * count
        Q[:, 0, 0] += wr
        Q[:, 1, 1] += wr
        Q[:, 2, 2] += wr
        Q[:, :3, 3] -= wr[:, None] * mean
        Q[:, 3, :3] -= wr[:, None] * mean
        Q[:, 3, 3] += wr * np.sum(mean * mean, axis=1)
    coords = decode(active, R)
    x = _solve_qef_in_cells(Q, coords.astype(np.float64))
    vertices = np.clip(x - coords, 0.0, 1.0).astype(np.float32)
    log.debug(
        "mesh_to_ovoxel: %d faces, %d hits, %d active cells, %d boundary edges, R=%d, %.2f s",
        len(faces), H, N, n_boundary, R, time.perf_counter() - t_start,
    )
    return OVoxel(coords.astype(np.int32), vertices, flags, R, canonical, outward)
