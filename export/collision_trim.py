"""Rest overlaps trimmed away: an authored object's bodies leave export without interpenetrating.

Ground-truth and asset meshes often intersect where two bodies meet (a door's edge sunk into its
frame, a drawer resting a few mm into its runner); a faithful decomposition keeps that overlap,
so the exported twin starts interpenetrating (a dynamic simulator pushes the bodies apart on the
first step) and a joint sweep sees the moving part slide into the partner piece next to the one
it overlapped at rest. ``trim_rest_overlaps`` removes those overlaps at rest, joint-independently
(the joints are never read, so a wrong joint still collides with the trimmed geometry):

- bodies are visited base first, then parts parent before child (then in the object's order);
  each part's pieces are cut against the final pieces of every body visited before it (the child
  yields to its parent; of two siblings, the later one yields);
- a pair of convex pieces overlaps when along every face normal of either the translation
  that separates them is more than ``tol_m``; the trimmed piece is cut by the plane of the other piece's support along the
  candidate direction (the other's face normals, the piece's own reversed) that removes the
  smallest share of the piece's extent, and the kept part is a convex hull again (``clean_hull``);
  edge-edge axes are not tried, so a pair separated only along one may lose a thin sliver;
- a piece wholly swallowed is dropped, unless that would leave its body without collision
  geometry (then the body keeps its pieces and a warning says so);
- how deep the authored pieces of two bodies overlapped at rest (their separating-axis depth
  over the pieces' face normals, the deepest over their pairs) is kept on both bodies'
  results (``CollisionResult.rest_overlap_m``): the authored meshes interfere that much, and a
  sweep discounts contacts up to that depth between the two bodies
  (``funart.sim_check.sweep``), since trimming removed only the overlap at rest.

Only bodies decomposed from meshes of parts without predictor scores are trimmed: a predicted
part overlapping its neighbour at rest (a duplicate, a mask over its parent) is evidence the
check must see, and mask-only bodies are exact cell boxes that never overlap. Overlaps up to
``tol_m`` (flat pieces thickened to ``min_thickness_m`` touch by about half of it) are left.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import trimesh

from funart.export.hulls import clean_hull
from funart.scene import BASE, ArticulatedObject


@dataclass(frozen=True)
class TrimStats:
    """What trimming did to one body: pieces cut and dropped, the deepest overlap removed (m),
    the partner bodies, and per partner the authored overlap depth at rest (m, ``sat_depth``)."""

    cut: int = 0
    dropped: int = 0
    deepest_m: float = 0.0
    partners: tuple[str, ...] = ()
    overlap_m: tuple[tuple[str, float], ...] = ()

    def note(self) -> str:
        what = f"{self.cut} piece(s) cut" + (f", {self.dropped} dropped" if self.dropped else "")
        return f"rest overlap trimmed: {what} where they sank into {', '.join(self.partners)} at rest (deepest {1000 * self.deepest_m:.1f} mm)"


class _Piece:
    """A convex piece with its vertices, outward face normals and box (cached for the tests)."""

    def __init__(self, mesh: trimesh.Trimesh):
        self.mesh = mesh
        self.v = np.asarray(mesh.vertices, dtype=np.float64)
        self.n = _unique_normals(mesh)
        self.lo, self.hi = self.v.min(axis=0), self.v.max(axis=0)


def _unique_normals(mesh: trimesh.Trimesh) -> np.ndarray:
    tri = mesh.vertices[mesh.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1)
    n = n[length > 1e-14] / length[length > 1e-14, None]
    return np.unique(np.round(n, 6), axis=0) if len(n) else np.eye(3)


def sat_depth(a: _Piece, b: _Piece) -> float:
    """Overlap depth (m) of two convex pieces: the smallest translation along any face normal of
    either that separates them (an upper bound of the penetration depth; <= 0 when apart)."""
    dirs = np.concatenate([a.n, b.n])
    pa, pb = a.v @ dirs.T, b.v @ dirs.T
    return float(np.minimum(pa.max(axis=0) - pb.min(axis=0), pb.max(axis=0) - pa.min(axis=0)).min())


def best_cut(piece: _Piece, other: _Piece, tol_m: float) -> tuple[np.ndarray, float, float, float] | None:
    """The cut that takes ``piece`` out of ``other``: (direction n, plane offset h, depth removed,
    share of the piece's extent along n removed), keeping ``piece`` ∩ {x : n·x >= h}; None when
    along some face normal of either the translation that separates them is at most ``tol_m``."""
    dirs = np.concatenate([other.n, -piece.n])
    pa, pb = piece.v @ dirs.T, other.v @ dirs.T  # (Va, D), (Vb, D)
    a_min, a_max, b_min, b_max = pa.min(axis=0), pa.max(axis=0), pb.min(axis=0), pb.max(axis=0)
    if np.any(np.minimum(a_max - b_min, b_max - a_min) <= tol_m):
        return None
    depth = b_max - a_min  # what must go from the piece's low side along each direction
    share = depth / np.maximum(a_max - a_min, 1e-12)
    k = int(np.argmin(share))
    return dirs[k], float(b_max[k]), float(depth[k]), float(share[k])


def cut_piece(mesh: trimesh.Trimesh, n: np.ndarray, h: float, min_thickness_m: float) -> trimesh.Trimesh | None:
    """The convex piece ``mesh`` ∩ {x : n·x >= h}; None when too little of it is left."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    s = v @ n - h
    keep = v[s >= 0]
    e = np.asarray(mesh.edges_unique)
    sa, sb = s[e[:, 0]], s[e[:, 1]]
    cross = (sa < 0) != (sb < 0)
    if cross.any():
        t = (sa[cross] / (sa[cross] - sb[cross]))[:, None]
        keep = np.concatenate([keep, v[e[cross, 0]] + t * (v[e[cross, 1]] - v[e[cross, 0]])])
    if len(keep) < 4:
        return None
    hull, _ = clean_hull(keep, min_thickness_m)
    return hull


def _boxes_overlap(a: _Piece, others: list[_Piece | None], tol_m: float) -> list[int]:
    idx = [i for i, o in enumerate(others) if o is not None]
    if not idx:
        return []
    lo = np.array([others[i].lo for i in idx])
    hi = np.array([others[i].hi for i in idx])
    hit = np.all(np.minimum(a.hi - lo, hi - a.lo) > tol_m, axis=1)  # the boxes' separating translation
    return [idx[i] for i in np.flatnonzero(hit)]


class _Body:
    """The pieces of one body while it is trimmed (None = dropped) and what happened to them."""

    def __init__(self, name: str, hulls: list[trimesh.Trimesh], cuttable: bool):
        self.name, self.cuttable = name, cuttable
        self.pieces: list[_Piece | None] = [_Piece(h) for h in hulls]
        self.cut: set[int] = set()
        self.deepest = 0.0
        self.partners: set[str] = set()
        self.overlap: dict[str, float] = {}

    def overlaps(self, other: str, depth: float) -> None:
        """Record an authored overlap of ``depth`` m with body ``other`` at rest."""
        self.overlap[other] = max(self.overlap.get(other, 0.0), depth)

    def apply(self, i: int, cut: tuple, other: str, min_thickness_m: float) -> None:
        n, h, depth, _ = cut
        kept = cut_piece(self.pieces[i].mesh, n, h, min_thickness_m)
        self.pieces[i] = None if kept is None else _Piece(kept)
        self.cut.add(i)
        self.deepest = max(self.deepest, depth)
        self.partners.add(other)

    def stats(self) -> TrimStats:
        dropped = sum(p is None for p in self.pieces)
        return TrimStats(len(self.cut) - dropped, dropped, self.deepest, tuple(sorted(self.partners)), tuple(sorted(self.overlap.items())))


def trim_pair(a: _Body, b: _Body, tol_m: float, min_thickness_m: float) -> None:
    """Cut every overlap deeper than ``tol_m`` between the pieces of bodies ``a`` and ``b``: of
    each overlapping pair, the piece (of a cuttable body) that loses the smaller share of its
    extent is cut out of the other (module docstring)."""
    for i in range(len(a.pieces)):
        for j in _boxes_overlap(a.pieces[i], b.pieces, tol_m) if a.pieces[i] is not None else ():
            pa, pb = a.pieces[i], b.pieces[j]
            if pa is None or pb is None:
                continue
            cut_a = best_cut(pa, pb, tol_m) if a.cuttable else None
            cut_b = best_cut(pb, pa, tol_m) if b.cuttable else None
            if cut_a is None and cut_b is None:
                continue
            depth = sat_depth(pa, pb)
            a.overlaps(b.name, depth)
            b.overlaps(a.name, depth)
            if cut_b is None or (cut_a is not None and cut_a[3] <= cut_b[3]):
                a.apply(i, cut_a, b.name, min_thickness_m)
            else:
                b.apply(j, cut_b, a.name, min_thickness_m)
            if a.pieces[i] is None:
                break


def trim_order(obj: ArticulatedObject) -> list[str]:
    """Bodies in trimming order: base, then parts by depth in the kinematic tree, then by index."""
    depth: dict[str, int] = {}

    def level(name: str) -> int:
        if name == BASE:
            return 0
        if name not in depth:
            depth[name] = 1 + level(obj.part(name).joint.parent)
        return depth[name]

    index = {p.name: i for i, p in enumerate(obj.parts)}
    return [BASE] + sorted(index, key=lambda p: (level(p), index[p]))


def _cuttable(result) -> bool:
    return result.method not in ("voxel_boxes", "source", "none")


def _authored(obj: ArticulatedObject, body: str) -> bool:
    part = obj.part(body)
    return part.mesh is not None and part.scores is None


def trim_rest_overlaps(obj: ArticulatedObject, results: dict, tol_m: float, min_thickness_m: float) -> dict:
    """``results`` (body -> ``CollisionResult``, object frame at rest) with rest overlaps trimmed
    (module docstring): each authored part against every body before it in ``trim_order``.
    Bodies with nothing trimmed are returned unchanged; trimmed ones carry a note and their
    authored overlap depth per partner (``rest_overlap_m``), and a body trimming would empty keeps
    its pieces, with a warning."""
    order = [b for b in trim_order(obj) if b in results and results[b].hulls]
    bodies = {b: _Body(b, results[b].hulls, _cuttable(results[b])) for b in order}
    for k, body in enumerate(order):
        if body != BASE and _authored(obj, body):
            for earlier in order[:k]:
                trim_pair(bodies[body], bodies[earlier], tol_m, min_thickness_m)
    out = dict(results)
    for b, state in bodies.items():
        if not state.overlap:
            continue
        stats, result = state.stats(), results[b]
        overlap = {**result.rest_overlap_m, **dict(stats.overlap_m)}
        kept = [p.mesh for p in state.pieces if p is not None]
        if not state.cut:
            out[b] = replace(result, rest_overlap_m=overlap)
        elif kept:
            out[b] = replace(result, hulls=kept, notes=[*result.notes, stats.note()], rest_overlap_m=overlap)
        else:
            warning = f"overlaps {', '.join(stats.partners)} at rest by up to {1000 * stats.deepest:.1f} mm; not trimmed (it would remove every piece)"
            out[b] = replace(result, warnings=[*result.warnings, warning], rest_overlap_m=overlap)
    return out
