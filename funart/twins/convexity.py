"""How far a collision mesh is from convex, and how deep two shapes really overlap.

MuJoCo collides the convex hull of every mesh geom, so a non-convex collision mesh fills its
cavities: a carcass given as one mesh becomes a solid block that swallows its drawers.

- ``convexity(mesh)``: ``concavity_m``, the depth of the deepest cavity the hull fills: the
  largest distance to the mesh's surface of a point inside the hull but outside the mesh's solid
  (over up to ``samples`` of the hull's vertices, ``samples`` points on its surface and
  ``samples`` points in its volume, seeded), so open recesses and enclosed voids both count; ``empty_fraction``, the
  share of the hull that is not the mesh's solid (1 - V_mesh / V_hull for a closed mesh, else
  the share of the volume samples outside it); the hull's and (closed meshes) the mesh's volume.
  A mesh is non-convex when ``concavity_m`` exceeds the threshold (by default FunArt's own
  decomposition threshold, ``CollisionConfig.threshold``: a decomposition FunArt makes would
  have split it).
- ``SolidQuery(mesh)``: inside tests and surface distances against one mesh (open3d ray
  casting). Inside is the majority of ``RAYS`` ray-parity votes: exact for a closed mesh, a vote
  for open or self-intersecting ones (where inside is not defined); depth = distance to the surface.
- ``overlap_depth(mesh, hull)``: the deepest point of either shape inside the other (the mesh
  as the solid it bounds, ``hull`` convex), i.e. how far they overlap with the mesh's real shape.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import trimesh

SAMPLES = 2000
RAYS = 5
_BLOCK = 1_000_000  # point x face-plane pairs per block in convex_depth


@dataclass(frozen=True)
class Convexity:
    """Convexity of one collision mesh (m, m^3); ``mesh_volume_m3`` None when it is not closed."""

    concavity_m: float
    hull_volume_m3: float
    mesh_volume_m3: float | None
    empty_fraction: float | None
    nonconvex: bool

    def to_dict(self) -> dict:
        return asdict(self)


def surface_points(mesh: trimesh.Trimesh, count: int, seed: int = 0) -> np.ndarray:
    """(<= 2 count, 3) up to ``count`` of the mesh's vertices (all of them, or a seeded subset) and
    ``count`` area-weighted samples of its surface."""
    v = np.asarray(mesh.vertices)
    if len(v) > count:
        v = v[np.random.default_rng(seed).choice(len(v), count, replace=False)]
    pts, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return np.concatenate([v, pts])


class SolidQuery:
    """Inside / distance queries against one mesh (open3d ``RaycastingScene``)."""

    def __init__(self, mesh: trimesh.Trimesh):
        import open3d as o3d

        self._o3d = o3d
        t = o3d.t.geometry.TriangleMesh()
        t.vertex.positions = o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32))
        t.triangle.indices = o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.int32))
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(t)
        self.bounds = mesh.bounds

    def _t(self, points: np.ndarray):
        return self._o3d.core.Tensor(np.asarray(points, dtype=np.float32).reshape(-1, 3))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) unsigned distance (m) to the surface."""
        return self.scene.compute_distance(self._t(points)).numpy().astype(np.float64)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: inside the solid (majority of RAYS ray-parity votes)."""
        return self.scene.compute_occupancy(self._t(points), nsamples=RAYS).numpy() > 0.5

    def depth(self, points: np.ndarray) -> np.ndarray:
        """(N,) depth (m) of each point inside the solid; 0 outside."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(pts))
        near = np.flatnonzero(np.all((pts >= self.bounds[0]) & (pts <= self.bounds[1]), axis=1))
        if len(near):
            inside = self.inside(pts[near])
            if inside.any():
                out[near[inside]] = self.distance(pts[near[inside]])
        return out


def convex_depth(hull: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N,) depth (m) of each point inside a convex mesh (distance to its nearest face plane); 0 outside."""
    n = hull.face_normals  # outward for a hull
    offsets = np.einsum("fi,fi->f", n, hull.triangles[:, 0])
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(len(pts))
    step = max(1, _BLOCK // max(len(n), 1))
    for s in range(0, len(pts), step):
        below = offsets[None, :] - pts[s:s + step] @ n.T  # [points, faces]: signed distance below each face plane
        out[s:s + step] = np.maximum(below.min(axis=1), 0.0)
    return out


def hull_volume_points(hull: trimesh.Trimesh, count: int, seed: int = 0) -> np.ndarray:
    """Up to ``count`` points uniformly inside a convex mesh (rejection from its box, seeded)."""
    rng = np.random.default_rng(seed)
    lo, hi = hull.bounds
    out: list[np.ndarray] = []
    n = 0
    for _ in range(8):
        cand = lo + rng.random((count, 3)) * (hi - lo)
        keep = cand[convex_depth(hull, cand) > 0]
        out.append(keep)
        n += len(keep)
        if n >= count:
            break
    pts = np.concatenate(out) if out else np.zeros((0, 3))
    return pts[:count]


def convexity(mesh: trimesh.Trimesh, threshold_m: float, samples: int = SAMPLES) -> Convexity:
    """Convexity of one collision mesh (see the module docstring)."""
    hull = mesh.convex_hull
    closed = bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0)
    vm = float(mesh.volume) if closed else None
    vh = float(hull.volume)
    if vm is not None and vh > 0 and vm >= vh * (1.0 - 1e-6):  # a closed mesh as big as its hull is convex
        return Convexity(0.0, vh, vm, 0.0, False)
    inner = hull_volume_points(hull, samples)
    probe = np.concatenate([surface_points(hull, samples), inner])
    q = SolidQuery(mesh)
    outside = ~q.inside(probe)
    concavity = float(q.distance(probe[outside]).max()) if outside.any() else 0.0
    if vm is not None and vh > 0:
        empty = float(max(0.0, 1.0 - vm / vh))
    else:
        empty = float(outside[len(probe) - len(inner):].mean()) if len(inner) else None
    return Convexity(concavity, vh, vm, empty, concavity > threshold_m)


def overlap_depth(mesh: trimesh.Trimesh, hull: trimesh.Trimesh, samples: int = SAMPLES) -> float:
    """Deepest point (m) of the convex ``hull`` inside the solid of ``mesh``, or of ``mesh``
    inside ``hull``; 0 when they do not overlap."""
    lo = np.maximum(mesh.bounds[0], hull.bounds[0])
    hi = np.minimum(mesh.bounds[1], hull.bounds[1])
    if np.any(lo > hi):
        return 0.0
    d1 = SolidQuery(mesh).depth(surface_points(hull, samples))
    d2 = convex_depth(hull, surface_points(mesh, samples))
    return float(max(d1.max(initial=0.0), d2.max(initial=0.0)))
