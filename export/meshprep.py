"""Mesh clean-up and analysis before convex decomposition: welding, components, convexity.

Imported meshes are rarely clean solids. PartNet-Mobility OBJs are triangle soups (every face has
its own vertices), most faces come twice back to back (double-sided), some are degenerate; so
without welding every face is its own 2-face "component" and no component is a volume. Here a
body mesh is welded and cleaned (``clean_mesh``), split into vertex-connected components
(``split_components``), and each component is measured: how far its convex hull strays from
its surface (``hull_gap_m``: 0 for a closed box, the depth of the opening for a drawer) and how
much of its area faces along the object axes (``aligned_fraction``: furniture panels are
axis-aligned in the object frame, where boxes fit them exactly).

Everything is deterministic: no random choice without a fixed seed, and the order of vertices,
faces and components follows the input's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import trimesh


@dataclass(frozen=True)
class CleanMesh:
    """A welded body mesh and what cleaning changed.

    mesh: no two vertices within the weld tolerance, no face with a repeated vertex or zero
    area, no face twice (in either winding); same frame and units as the input.
    """

    mesh: trimesh.Trimesh
    merged_vertices: int
    degenerate_faces: int
    duplicate_faces: int

    def notes(self) -> list[str]:
        """What cleaning did, for the body's report (empty when nothing changed)."""
        out = []
        if self.merged_vertices:
            out.append(f"welded {self.merged_vertices} duplicate vertices")
        if self.degenerate_faces:
            out.append(f"dropped {self.degenerate_faces} degenerate faces")
        if self.duplicate_faces:
            out.append(f"dropped {self.duplicate_faces} duplicate (back-to-back) faces")
        return out


def clean_mesh(mesh: trimesh.Trimesh, weld_m: float) -> CleanMesh:
    """Weld vertices closer than about ``weld_m`` (m), drop degenerate and duplicate faces.

    Vertices are welded by snapping to a grid of ``weld_m`` cells (exact copies, as in triangle
    soups, always merge; two vertices closer than ``weld_m`` but in different cells do not).
    A face is degenerate when two of its corners weld together or its area is below
    ``weld_m ** 2 / 2``; two faces are duplicates when they use the same three vertices (a
    back-to-back pair keeps its first face).
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    cells = np.floor(v / weld_m + 0.5).astype(np.int64)
    _, first, inverse = np.unique(cells, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)  # keep vertices in order of first use
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    faces = rank[inverse.reshape(-1)][f]
    verts = v[first[order]]
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    tri = verts[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    degenerate = repeated | (area < 0.5 * weld_m**2)
    faces = faces[~degenerate]
    _, keep = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    keep = np.sort(keep)
    n_dupes = len(faces) - len(keep)
    faces = faces[keep]
    used = np.zeros(len(verts), dtype=bool)
    used[faces.reshape(-1)] = True
    remap = np.cumsum(used) - 1
    out = trimesh.Trimesh(verts[used], remap[faces], process=False)
    return CleanMesh(out, int(len(v) - len(verts)), int(degenerate.sum()), int(n_dupes))


def split_components(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """Vertex-connected components of ``mesh`` (faces sharing a vertex are connected), in order
    of their first face; each component is oriented consistently when it is closed."""
    if len(mesh.faces) == 0:
        return []
    f = np.asarray(mesh.faces, dtype=np.int64)
    n = len(mesh.vertices)
    rows = np.concatenate([f[:, 0], f[:, 1]])
    cols = np.concatenate([f[:, 1], f[:, 2]])
    graph = scipy.sparse.coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n))
    _, labels = scipy.sparse.csgraph.connected_components(graph, directed=False)
    face_label = labels[f[:, 0]]
    _, first = np.unique(face_label, return_index=True)
    out = []
    for label in face_label[np.sort(first)]:
        part = mesh.submesh([np.flatnonzero(face_label == label)], append=True, repair=False)
        part = trimesh.Trimesh(part.vertices, part.faces, process=False)
        if part.is_watertight:
            trimesh.repair.fix_normals(part)
        out.append(part)
    return out


def is_solid(mesh: trimesh.Trimesh) -> bool:
    """A closed, consistently wound surface enclosing a positive volume."""
    return bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0)


def hull_gap_m(mesh: trimesh.Trimesh, hull: trimesh.Trimesh, spacing_m: float = 0.02, max_samples: int = 1024,
               stop_above_m: float = np.inf) -> float:
    """Largest distance (m) from the surface of ``hull`` to the surface of ``mesh``.

    0 when the hull is the mesh (a convex solid, a flat convex panel); the depth of the cavity
    a hull would fill otherwise (a drawer's open top, the inside of an L). Measured exactly
    (closest points, ``funart.raycast``, float32) at the hull's face centres, vertices and ``area / spacing_m**2`` surface
    samples (64 to ``max_samples``, seed 0), so an opening wider than about the sample spacing
    is found. The face centres go first (where a hull strays most) and the measurement stops
    as soon as a distance exceeds ``stop_above_m`` (the value returned is then a lower bound).
    """
    if is_solid(mesh) and mesh.volume >= hull.volume * (1.0 - 1e-9):
        return 0.0
    from funart.raycast import Raycaster

    n = int(np.clip(np.ceil(hull.area / spacing_m**2), 64, max_samples))
    samples, _ = trimesh.sample.sample_surface(hull, n, seed=0)
    caster = Raycaster([(mesh.vertices, mesh.faces)])
    gap = 0.0
    for points in (hull.triangles_center, np.concatenate([hull.vertices, samples])):
        closest, _ = caster.closest_points(points)
        gap = max(gap, float(np.linalg.norm(closest - points, axis=1).max()))
        if gap > stop_above_m:
            break
    return gap


def aligned_fraction(mesh: trimesh.Trimesh, tol_deg: float = 2.0) -> float:
    """Fraction of the surface area whose normal lies within ``tol_deg`` of an axis of the
    mesh's frame (1 for a box in its own frame, about 0.3 for a cylinder along z)."""
    area = mesh.area_faces
    total = float(area.sum())
    if total <= 0:
        return 1.0
    normals = np.abs(np.asarray(mesh.face_normals))
    aligned = normals.max(axis=1) >= np.cos(np.radians(tol_deg))
    return float(area[aligned].sum() / total)


def decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh | None:
    """Quadric decimation (open3d) of a closed mesh to at most ``max_faces`` faces.

    Returns None when the result is no longer a closed solid or lost more than 2 % of the
    volume (the caller then decomposes the component another way).
    """
    import open3d as o3d

    o3 = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices)), o3d.utility.Vector3iVector(np.asarray(mesh.faces, dtype=np.int32)))
    small = o3.simplify_quadric_decimation(int(max_faces))
    out = trimesh.Trimesh(np.asarray(small.vertices), np.asarray(small.triangles), process=False)
    out = clean_mesh(out, 1e-9).mesh
    if len(out.faces) == 0 or len(out.faces) > max_faces or not out.is_watertight:
        return None
    trimesh.repair.fix_normals(out)
    if not is_solid(out) or abs(out.volume - mesh.volume) > 0.02 * mesh.volume:
        return None
    return out
