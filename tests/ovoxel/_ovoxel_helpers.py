"""Helpers of the O-Voxel tests: analytic shapes, distances and a tiny two-part object, built in code."""

from __future__ import annotations

import numpy as np
import trimesh

from funart.geometry import Canonicalization
from funart.scene import ArticulatedObject, FunctionalElement, Joint, Part


def box_mesh(extents, centre=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(centre))


def canonical_for_bounds(lo, hi, margin: float = 0.9) -> Canonicalization:
    """A canonical frame holding the box [lo, hi] with some room (closed shapes stay inside the cube)."""
    return Canonicalization.from_points(np.array([lo, hi], dtype=np.float64), margin=margin)


def mesh_chamfer(a: trimesh.Trimesh, b: trimesh.Trimesh, n: int = 5000) -> float:
    """Symmetric Chamfer distance between two surfaces: mean point-to-surface distance of n
    deterministic samples of each onto the other, averaged (m)."""
    pa, _ = trimesh.sample.sample_surface(a, n, seed=0)
    pb, _ = trimesh.sample.sample_surface(b, n, seed=1)
    return 0.5 * (float(surface_distance(b, pa).mean()) + float(surface_distance(a, pb).mean()))


def surface_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Exact distance of points to a mesh surface."""
    _, d, _ = trimesh.proximity.closest_point(mesh, points)
    return d


def make_two_part_object() -> ArticulatedObject:
    """A cabinet: a 0.4 x 0.3 x 0.5 box base with a door slab in front (-Y) and a handle on the door."""
    base = box_mesh((0.4, 0.3, 0.5), (0.0, 0.0, 0.25))
    slab = box_mesh((0.38, 0.02, 0.46), (0.0, -0.165, 0.25))
    handle = box_mesh((0.03, 0.03, 0.12), (0.14, -0.19, 0.25))
    door_mesh = trimesh.util.concatenate([slab, handle])
    handle_faces = np.arange(len(slab.faces), len(slab.faces) + len(handle.faces))
    door = Part(
        "door0",
        "door",
        Joint("revolute", (0.0, 0.0, 1.0), (-0.19, -0.165, 0.0), -1.6, 0.0),
        mesh=door_mesh,
        fies=[FunctionalElement("door0_handle", "handle", face_indices=handle_faces)],
    )
    return ArticulatedObject("cabinet0", "cabinet", base_mesh=base, parts=[door])
