"""Convex hulls that MuJoCo, USD and URDF consumers accept: closed, of some thickness.

Qhull (MuJoCo's compiler) fails on planar point sets, so a flat piece (a single-sided panel, a
flat box) is grown symmetrically to a minimum thickness; a needle or a point cannot be repaired
and is dropped, with a warning.
"""

from __future__ import annotations

import numpy as np
import scipy.spatial
import trimesh


def principal_extents(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extents (3,) of (N, 3) points along their principal directions (rows of (3, 3)), ascending."""
    p = np.asarray(points, dtype=np.float64)
    c = p - p.mean(0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    proj = c @ vt.T
    ext = proj.max(0) - proj.min(0)
    order = np.argsort(ext)
    return ext[order], vt[order]


def clean_hull(points: np.ndarray, min_thickness_m: float) -> tuple[trimesh.Trimesh | None, str | None]:
    """Convex hull of (N, 3) points, thickened when planar; None when it is a needle or a point.

    Returns (hull or None, warning or None). A hull thinner than ``min_thickness_m`` along its
    thinnest principal direction is grown symmetrically to that thickness (Qhull and MuJoCo fail
    on planar hulls); one with two extents below it cannot be repaired and is dropped.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < 3:
        return None, f"dropped a hull with {len(points)} points"
    try:
        qh = scipy.spatial.ConvexHull(points, qhull_options="QbB Pp Qt")
        outline = points[qh.vertices]
    except scipy.spatial.QhullError:  # flat: the corners of its in-plane hull stand for it
        qh, outline = None, _flat_outline(points)
    ext, dirs = principal_extents(outline)
    if ext[1] < min_thickness_m:
        return None, f"dropped a degenerate hull (extents {np.round(ext, 6).tolist()} m)"
    if qh is not None and ext[0] >= min_thickness_m and qh.volume > 0:
        mesh = _hull_mesh(points, qh)
        if _wound_once(mesh):
            return mesh, None
        # else Qhull's triangulation of a nearly coplanar facet overlaps itself: joggled below
    points, warning = outline, None
    if ext[0] < min_thickness_m:
        delta = 0.5 * (min_thickness_m - ext[0]) * dirs[0]
        points = np.concatenate([outline + delta, outline - delta])
        warning = f"thickened a planar hull from {ext[0]:.2e} m to {min_thickness_m:g} m"
    error = "no volume"
    for options in ("QbB Pp Qt", "QbB Pp QJ"):  # trimesh's default, then joggled input
        try:
            qh = scipy.spatial.ConvexHull(points, qhull_options=options)
        except scipy.spatial.QhullError as exc:
            error = f"QhullError: {str(exc).strip().splitlines()[0]}"
            continue
        if len(qh.simplices) >= 4 and qh.volume > 0:
            mesh = _hull_mesh(points, qh)
            if _wound_once(mesh):
                return mesh, warning
            error = "its triangles overlap"
    return None, f"dropped a hull Qhull could not close ({error})"


def _wound_once(mesh: trimesh.Trimesh) -> bool:
    """Every directed edge used once: the triangles close the surface consistently wound (Qhull's
    "Qt" can triangulate a facet of nearly coplanar points into overlapping triangles)."""
    f = np.asarray(mesh.faces, dtype=np.int64)
    keys = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]) @ np.array([len(mesh.vertices), 1])
    return len(np.unique(keys)) == len(keys)


def _flat_outline(points: np.ndarray) -> np.ndarray:
    """The corners of the in-plane hull of a flat (N, 3) point set (all of them if collinear)."""
    sample = points[:: max(1, len(points) // 2048)]
    centre = sample.mean(axis=0)
    _, _, vt = np.linalg.svd(sample - centre, full_matrices=False)
    try:
        return points[scipy.spatial.ConvexHull((points - centre) @ vt[:2].T, qhull_options="Pp").vertices]
    except scipy.spatial.QhullError:  # collinear or a point
        return points


def qhull_mesh(points: np.ndarray, options: str = "QbB Pp Qt") -> trimesh.Trimesh:
    """Convex hull of (N, 3) points as a mesh of its vertices with outward-wound faces."""
    return _hull_mesh(points, scipy.spatial.ConvexHull(points, qhull_options=options))


def _hull_mesh(points: np.ndarray, qh: scipy.spatial.ConvexHull) -> trimesh.Trimesh:
    """The mesh of a Qhull result: its vertices, its triangles wound outward. Qhull's simplicial
    facets close by construction, so no mesh processing (``trimesh.convex.convex_hull`` adds a
    pass that costs ~10x more on the thousands of small pieces of a body)."""
    remap = np.full(len(points), -1, dtype=np.int64)
    remap[qh.vertices] = np.arange(len(qh.vertices))
    vertices, faces = points[qh.vertices], remap[qh.simplices]
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    inward = np.einsum("ij,ij->i", normals, qh.equations[:, :3]) < 0
    faces[inward] = faces[inward][:, ::-1]
    return trimesh.Trimesh(vertices, faces, process=False)


def clean_hulls(pieces: list[np.ndarray], min_thickness_m: float) -> tuple[list[trimesh.Trimesh], list[str]]:
    """``clean_hull`` over vertex arrays; returns the kept hulls and the warnings."""
    hulls, warnings = [], []
    for points in pieces:
        hull, warning = clean_hull(points, min_thickness_m)
        if warning:
            warnings.append(warning)
        if hull is not None:
            hulls.append(hull)
    return hulls, warnings
