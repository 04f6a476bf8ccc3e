"""Geometric plausibility of a joint against the part's own geometry, independent of collisions.

The sweep finds collisions; these checks catch the wrong joints a sweep cannot see because they
touch nothing: a door sliding along its hinge, a drawer pushed into an empty carcass, a door
spinning in its own plane. All work on points in the object frame at rest (mesh samples or
O-Voxel cell centres, ``body_points``) and the joint's motion, so they judge ground truth,
corruptions and predictions alike.

- ``exposure_normal``: the outward direction of the face the part sits in: of the six
  directions of the object's upright box (its footprint's yaw, ``upright_frame``), the one from
  which most of the part is visible (not covered by the object's other bodies) while the
  object backs it on the opposite side, weighted down by how far the part sits from the
  object's outer box on that side;
- ``motion_class``: the joint relative to that face: ``hinge_vertical`` / ``hinge_horizontal``
  (an in-plane axis with the part on one side of it), ``pivot`` (an in-plane axis through the
  part), ``spin`` (about the normal), ``pull`` (sliding along the normal), ``slide_vertical`` /
  ``slide_horizontal`` (sliding in the plane), ``oblique``;
- ``inward_depth``: the largest displacement of any part point into the object (along -n) over
  the range: opening moves a part out of or along what holds it, never into it;
- ``opening_cleared``: whether the motion uncovers the opening the part closes: at a limit the
  part has moved out along n by half its depth, or vacated half of its footprint on the face;
- ``spin_offset``: how far a spinning part's axis passes from its centre (knobs turn about
  themselves);
- ``closed_value``: where a part that stands open at rest (a PartNet-Mobility door posed open)
  closes: the limit of its range at which it lies within the rest of the object's box; the
  other checks then judge it from there (``PartGeometry.moved_to``), since each of them reads
  the rest pose as the closed one;
- ``attachment_gap``: how far the moving part gets from its parent over the range. A joint
  joins the part to its parent where they meet: a hinge line lies on the seam, so the part's
  points nearest the hinge stay where they are and the part stays next to its parent at every
  angle; a drawer slides along its carcass. An axis moved off the seam (in front of the
  cabinet, past the door's edge, through its middle) carries the whole part away from what it
  is hinged to, although it may touch nothing.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from funart.scene import BASE, ArticulatedObject, Joint

MOTION_CLASSES: tuple[str, ...] = ("hinge_vertical", "hinge_horizontal", "pivot", "spin", "pull", "slide_vertical", "slide_horizontal", "oblique")
_COS30, _SIN30 = math.cos(math.radians(30.0)), 0.5
SAMPLE_SPACING_M = 0.005
MIN_SAMPLES, MAX_SAMPLES = 2000, 40000
ATTACHMENT_POINTS, ATTACHMENT_TARGET_POINTS = 1000, 10000


def body_points(obj: ArticulatedObject, body: str, cells=None, spacing_m: float = SAMPLE_SPACING_M) -> np.ndarray:
    """(N, 3) points spanning a body's surface at rest, object frame, m: area-weighted samples
    of its mesh about ``spacing_m`` apart (between MIN_SAMPLES and MAX_SAMPLES; fixed seed: the
    same points every time) plus its vertices, else its O-Voxel cell centres (``cells``: the
    object's ``cells.CellObject``); empty without either."""
    mesh = obj.base_mesh if body == BASE else obj.part(body).mesh
    if mesh is not None and len(mesh.faces):
        import trimesh

        count = int(np.clip(mesh.area / spacing_m**2, MIN_SAMPLES, MAX_SAMPLES))
        samples, _ = trimesh.sample.sample_surface(mesh, count, seed=0)
        verts = np.asarray(mesh.vertices, dtype=np.float64)
        if len(verts) > count:
            verts = verts[np.linspace(0, len(verts) - 1, count).astype(np.int64)]
        return np.concatenate([np.asarray(samples, dtype=np.float64), verts])
    if cells is not None and body in cells.bodies:
        pts = cells.centres[cells.bodies[body]]
        return pts[np.linspace(0, len(pts) - 1, MAX_SAMPLES).astype(np.int64)] if len(pts) > MAX_SAMPLES else pts
    return np.zeros((0, 3))


def _spacing(points: np.ndarray) -> float:
    """Typical spacing (m) of surface points: sqrt(area of their box's largest faces / count)."""
    ext = np.sort(np.ptp(points, axis=0))
    return float(math.sqrt(max(ext[2] * ext[1] + ext[2] * ext[0], 1e-12) / max(len(points), 1)))


@dataclass(frozen=True)
class PartGeometry:
    """A part's points and its surroundings at rest (object frame, m).

    part: (N, 3) the part's own points; moving: (M, 3) the part and its descendants; others:
    (K, 3) every other body of the object; parent: (L, 3) the parent body; normals: the exposure normals (unit, best first,
    ``exposure_normals``); cell: the resolution the footprint is judged at.
    """

    part: np.ndarray
    moving: np.ndarray
    others: np.ndarray
    parent: np.ndarray
    normals: tuple[np.ndarray, ...]
    cell: float

    @functools.cached_property
    def parent_tree(self):
        """A k-d tree of the parent's points (every other body's when the parent has none),
        None without either; built once per geometry (``attachment_gap``)."""
        from scipy.spatial import cKDTree

        target = self.parent if len(self.parent) else self.others
        if len(target) > ATTACHMENT_TARGET_POINTS:  # an even subset: distances off by at most its spacing
            target = target[np.linspace(0, len(target) - 1, ATTACHMENT_TARGET_POINTS).astype(np.int64)]
        return cKDTree(target) if len(target) else None

    @property
    def normal(self) -> np.ndarray:
        """The best exposure normal."""
        return self.normals[0]

    def extent_along(self, n: np.ndarray) -> float:
        return max(float(np.ptp(self.part @ n)), self.cell)

    def moved_to(self, joint: Joint, q: float) -> "PartGeometry":
        """The same part moved by ``joint`` to ``q`` (its exposure normals found again there)."""
        part, moving = moved(self.part, joint, q), moved(self.moving, joint, q)
        return PartGeometry(part, moving, self.others, self.parent, tuple(exposure_normals(part, self.others, self.cell)), self.cell)

    @classmethod
    def of(cls, obj: ArticulatedObject, part: str, cells=None, points: dict | None = None) -> "PartGeometry | None":
        """None when the part has no geometry. ``points``: a dict to cache each body's points in
        across the parts (and joint variants) of one object."""
        moving_names = _subtree(obj, part)
        pts = points if points is not None else {}
        for b in [BASE] + [p.name for p in obj.parts]:
            if b not in pts:
                pts[b] = body_points(obj, b, cells)
        own = pts[part]
        if len(own) < 4:
            return None
        moving = np.concatenate([pts[b] for b in moving_names])
        others = [pts[b] for b in pts if b not in moving_names and len(pts[b])]
        others_pts = np.concatenate(others) if others else np.zeros((0, 3))
        ext = np.ptp(own, axis=0)
        spacing = max(_spacing(pts[b]) for b in pts if len(pts[b]) > 3)
        cell = max(float(ext.max()) / 32.0, 1.5 * spacing, 1e-3)
        parent = pts.get(obj.part(part).joint.parent, np.zeros((0, 3)))
        return cls(own, moving, others_pts, parent, tuple(exposure_normals(own, others_pts, cell)), cell)


def _subtree(obj: ArticulatedObject, part: str) -> list[str]:
    out, stack = [], [part]
    while stack:
        p = stack.pop()
        out.append(p)
        stack.extend(q.name for q in obj.parts if q.joint.parent == p)
    return out


def _visibility(part: np.ndarray, others: np.ndarray, axis: int, sign: int, cell: float) -> tuple[float, float]:
    """(area m^2 of the part's projection along ``sign * e_axis`` that no other body covers
    beyond it in that direction, fraction of the projection that is covered), points in a frame
    whose axes are the candidate directions."""
    u, v = [a for a in range(3) if a != axis]
    lo = part[:, [u, v]].min(0)
    shape = tuple(int(s) for s in np.floor(np.ptp(part[:, [u, v]], axis=0) / cell) + 1)
    ij = np.floor((part[:, [u, v]] - lo) / cell).astype(np.int64)
    front = np.full(shape, -np.inf)
    np.maximum.at(front, (ij[:, 0], ij[:, 1]), sign * part[:, axis])
    occupied = np.isfinite(front)
    covered = np.zeros(shape, dtype=bool)
    if len(others):
        io = np.floor((others[:, [u, v]] - lo) / cell).astype(np.int64)
        ok = np.all((io >= 0) & (io < np.asarray(shape)), axis=1)
        far = np.full(shape, -np.inf)
        np.maximum.at(far, (io[ok, 0], io[ok, 1]), sign * others[ok, axis])
        covered = occupied & (far > front + 0.1 * cell)
    n = max(int(occupied.sum()), 1)
    return float((occupied & ~covered).sum()) * cell * cell, float(covered.sum()) / n


def upright_frame(points: np.ndarray) -> np.ndarray:
    """(3, 3) rows = the object's horizontal box axes (yaw of the smallest-area rectangle around
    its footprint) and +Z: objects stand upright, but a scan's frame need not follow their sides."""
    import trimesh

    xy = points[:: max(1, len(points) // 20000), :2]
    try:
        T2, _ = trimesh.bounds.oriented_bounds_2D(xy)
        c, s = T2[0, 0], T2[0, 1]  # rotation part maps points into the rectangle's frame
    except Exception:  # degenerate footprints: the object frame as it is
        c, s = 1.0, 0.0
    yaw = math.atan2(s, c)
    yaw = (yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4  # the box axes nearest to the object's own
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def exposure_normals(part: np.ndarray, others: np.ndarray, cell: float, keep: float = 0.3) -> list[np.ndarray]:
    """Unit outward normals (object frame) of the faces the part sits in, best first (module
    docstring): every direction scoring at least ``keep`` of the best (a drawer under an open
    top is seen from the front and from above)."""
    allpts = np.concatenate([part, others]) if len(others) else part
    R = upright_frame(allpts)
    p, o, a = part @ R.T, others @ R.T, allpts @ R.T
    olo, ohi = a.min(0), a.max(0)
    plo, phi = p.min(0), p.max(0)
    tau = 0.1 * float((ohi - olo).max())
    vis = {(axis, sign): _visibility(p, o, axis, sign, cell) for axis in range(3) for sign in (-1, 1)}
    scores = []
    for axis in range(3):
        for sign in (-1, 1):
            gap = (ohi[axis] - phi[axis]) if sign > 0 else (plo[axis] - olo[axis])
            # seen from outside on this side, backed by the object on the other
            score = vis[axis, sign][0] * (0.05 + vis[axis, -sign][1]) * math.exp(-max(gap, 0.0) / max(tau, 1e-6))
            scores.append((score, axis, sign))
    best = max(s for s, _, _ in scores)
    if best <= 0:
        return [R.T @ np.array([0.0, -1.0, 0.0])]
    ranked = sorted(((s, a, g) for s, a, g in scores if s >= keep * best), key=lambda t: -t[0])
    return [R.T @ (g * np.eye(3)[a]) for _, a, g in ranked]


def motion_classes(joint: Joint, geometry: PartGeometry) -> tuple[str, ...]:
    """The joint's class relative to each of the part's exposure normals (best first)."""
    return tuple(motion_class(joint, geometry, n) for n in geometry.normals)


def motion_class(joint: Joint, geometry: PartGeometry, n: np.ndarray | None = None, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> str:
    """The joint's class relative to the face with outward normal ``n`` (default the best
    exposure normal; module docstring); "fixed" for fixed joints."""
    if joint.type == "fixed":
        return "fixed"
    a = joint.axis_array / np.linalg.norm(joint.axis_array)
    n = geometry.normal if n is None else n
    c = abs(float(a @ n))
    vertical = abs(float(a @ up))
    if joint.type == "prismatic":
        if c > _COS30:
            return "pull"
        if c < _SIN30:
            return "slide_vertical" if vertical > _COS30 else ("slide_horizontal" if vertical < _SIN30 else "oblique")
        return "oblique"
    if c > _COS30:
        return "spin"
    if c >= _SIN30:
        return "oblique"
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    t = (geometry.part - joint.origin_array) @ u
    span = float(np.ptp(t))
    one_side = t.min() >= -0.2 * span or t.max() <= 0.2 * span
    if not one_side:
        return "pivot"
    return "hinge_vertical" if vertical > _COS30 else ("hinge_horizontal" if vertical < _SIN30 else "oblique")


def _limits(joint: Joint) -> tuple[float, float]:
    if joint.type == "continuous":
        return -math.pi, math.pi
    return joint.limits if joint.limits is not None else (0.0, 0.0)


def range_values(joint: Joint, n: int = 9) -> np.ndarray:
    """(k,) joint values spread over the range, rest excluded."""
    lo, hi = _limits(joint)
    vals = np.linspace(lo, hi, n)
    return vals[np.abs(vals) > 1e-12]


def moved(points: np.ndarray, joint: Joint, q: float) -> np.ndarray:
    T = joint.motion(float(q))
    return points @ T[:3, :3].T + T[:3, 3]


def inward_depth(geometry: PartGeometry, joint: Joint, values: np.ndarray | None = None) -> float:
    """Largest displacement (m) of any moving point into the object (along minus any exposure
    normal) over the range, counting only points that end inside the object's box (a door
    folded back beside its carcass is not inside it)."""
    values = range_values(joint) if values is None else values
    pts = geometry.moving
    allpts = np.concatenate([geometry.part, geometry.others]) if len(geometry.others) else geometry.part
    R = upright_frame(allpts)
    box = allpts @ R.T
    lo, hi = box.min(0) + geometry.cell, box.max(0) - geometry.cell
    normals = np.stack(geometry.normals)
    best = 0.0
    for q in values:
        mq = moved(pts, joint, q)
        local = mq @ R.T
        inside = np.all((local > lo) & (local < hi), axis=1)
        if inside.any():
            d = (mq[inside] - pts[inside]) @ (-normals.T)  # (P, n_normals)
            best = max(best, float(d.max()))
    return best


OPEN_REL = 0.25
"""a part point farther than this share of the part's size outside the rest of the object's box
is 'out' (a door standing open), not merely proud of the front by its thickness"""
OPEN_SHARE, CLOSED_SHARE = 0.5, 0.05


def _share_out(points: np.ndarray, lo: np.ndarray, hi: np.ndarray, margin: float) -> float:
    out = np.maximum(lo - points, 0.0).max(axis=1) + np.maximum(points - hi, 0.0).max(axis=1)
    return float(np.mean(out > margin))


def closed_value(geometry: PartGeometry, joint: Joint) -> float:
    """Where the part closes (joint units): 0 (its rest pose) unless at rest at least
    ``OPEN_SHARE`` of its points lie more than ``OPEN_REL`` of its size outside the box of the
    object's other bodies while at a limit of its range at most ``CLOSED_SHARE`` do; then that
    limit (of two, the one with fewer points out, then the one nearer rest)."""
    if joint.type not in ("revolute", "prismatic") or not len(geometry.others):
        return 0.0
    lo, hi = geometry.others.min(axis=0), geometry.others.max(axis=0)
    margin = OPEN_REL * float(np.ptp(geometry.part, axis=0).max())
    if _share_out(geometry.part, lo, hi, margin) < OPEN_SHARE:
        return 0.0
    best = None
    for q in _limits(joint):
        if abs(q) < 1e-12:
            continue
        share = _share_out(moved(geometry.part, joint, q), lo, hi, margin)
        if share <= CLOSED_SHARE and (best is None or (share, abs(q)) < best[:2]):
            best = (share, abs(q), q)
    return 0.0 if best is None else float(best[2])


def _footprint(points: np.ndarray, n: np.ndarray, origin: np.ndarray, basis: np.ndarray, cell: float, shape: tuple[int, int]) -> np.ndarray:
    uv = (points - origin) @ basis.T
    ij = np.floor(uv / cell).astype(np.int64)
    ok = np.all((ij >= 0) & (ij < np.asarray(shape)), axis=1)
    grid = np.zeros(shape, dtype=bool)
    grid[ij[ok, 0], ij[ok, 1]] = True
    return grid


def opening_cleared(geometry: PartGeometry, joint: Joint) -> tuple[bool, dict]:
    """(cleared, details): at either limit the part has moved out along an exposure normal by
    half its depth, or vacated at least half of its rest footprint on that face."""
    details: dict = {}
    cleared = False
    for k, n in enumerate(geometry.normals):
        ok, d = _cleared_along(geometry, joint, n)
        details[f"normal{k}"] = {"normal": [round(float(x), 4) for x in n], **d}
        cleared |= ok
    return cleared, details


def _cleared_along(geometry: PartGeometry, joint: Joint, n: np.ndarray) -> tuple[bool, dict]:
    from scipy import ndimage

    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1)
    basis = np.stack([e1, np.cross(n, e1)])
    pts = geometry.part
    cell = geometry.cell
    uv = pts @ basis.T
    origin = basis.T @ (uv.min(0) - 2 * cell)  # a point of the plane's frame (only its projection matters)
    shape = tuple(int(s) for s in np.ceil((np.ptp(uv, axis=0) + 4 * cell) / cell) + 1)
    rest = ndimage.binary_fill_holes(ndimage.binary_closing(_footprint(pts, n, origin, basis, cell, shape), iterations=2))
    area = max(int(rest.sum()), 1)
    out: dict = {"footprint_cells": area}
    cleared = False
    lo, hi = _limits(joint)
    for q in (lo, hi):
        if abs(q) < 1e-12:
            continue
        mq = moved(pts, joint, q)
        outward = float((mq.mean(0) - pts.mean(0)) @ n) / geometry.extent_along(n)
        vacated = 1.0 - float((rest & _footprint(mq, n, origin, basis, cell, shape)).sum()) / area
        out[f"q={q:.4g}"] = {"outward_depths": outward, "vacated_fraction": vacated}
        cleared |= outward >= 0.5 or vacated >= 0.5
    return cleared, out


def is_round(geometry: PartGeometry, joint: Joint, ratio: float = 0.7) -> bool:
    """True when the part's two extents across the axis are alike (a knob, not a lever)."""
    a = joint.axis_array / np.linalg.norm(joint.axis_array)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    ext = sorted([float(np.ptp(geometry.part @ e1)), float(np.ptp(geometry.part @ e2))])
    return ext[1] <= 0 or ext[0] / ext[1] >= ratio


def spin_offset(geometry: PartGeometry, joint: Joint) -> tuple[float, float]:
    """(distance m of the axis line from the part's centre, the part's extent across the axis)."""
    from funart.geometry import point_line_distance

    a = joint.axis_array / np.linalg.norm(joint.axis_array)
    centre = 0.5 * (geometry.part.min(0) + geometry.part.max(0))
    d = float(point_line_distance(centre[None], joint.origin_array, a)[0])
    rel = geometry.part - centre
    across = rel - np.outer(rel @ a, a)
    return d, 2.0 * float(np.linalg.norm(across, axis=1).max())




def attachment_gap(geometry: PartGeometry, joint: Joint, values: np.ndarray | None = None) -> tuple[float, float]:
    """(gap at rest, largest gap over the range) in m: the smallest distance from any moving
    point to the parent's points (to every other body's when the parent has none; module
    docstring). At most ``ATTACHMENT_POINTS`` moving points and ``ATTACHMENT_TARGET_POINTS``
    parent points (fixed, evenly spread subsets)."""
    tree = geometry.parent_tree
    if tree is None or len(geometry.moving) == 0:
        return 0.0, 0.0
    values = range_values(joint) if values is None else values
    pts = geometry.moving
    if len(pts) > ATTACHMENT_POINTS:
        pts = pts[np.linspace(0, len(pts) - 1, ATTACHMENT_POINTS).astype(np.int64)]
    rest = float(tree.query(pts, k=1)[0].min())
    moved_all = np.concatenate([moved(pts, joint, q) for q in values]) if len(values) else pts
    d = tree.query(moved_all, k=1)[0].reshape(-1, len(pts))
    return rest, max(rest, float(d.min(1).max()))
