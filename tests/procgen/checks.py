"""Shared geometric checks for procedural objects (used by the object and scene tests)."""

from __future__ import annotations

import itertools

import numpy as np
import trimesh
from trimesh.collision import CollisionManager

from funart.procgen.collision import Sweeper, object_obstacles, rest_contacts
from funart.procgen.csg import intersection_volume
from funart.scene.bodies import fie_bodies_as_parts

# parts (and jointed FIEs, as bodies) that must collide when their joint is wrong (buttons move
# freely outward, knobs spin)
WRONG_MUST_COLLIDE = {"door", "drawer", "lid", "flap", "sliding_door", "window", "seat", "switch"}


def bodies(obj):
    """Every rigid body: the base and parts with their jointed FIEs cut out, and those FIEs."""
    split = fie_bodies_as_parts(obj)
    out = [("base", split.base_mesh)]
    out += [(p.name, p.mesh) for p in split.parts]
    return out


def assert_closed_mesh(mesh: trimesh.Trimesh, what: str) -> None:
    assert mesh.is_watertight, f"{what}: not watertight"
    assert mesh.is_winding_consistent, f"{what}: inconsistent winding"
    assert mesh.volume > 0, f"{what}: non-positive volume {mesh.volume}"
    assert mesh.body_count == 1, f"{what}: {mesh.body_count} bodies, expected one"
    assert len(mesh.faces) == len(mesh.faces[mesh.nondegenerate_faces(height=1e-12)]), f"{what}: degenerate faces"


def assert_no_rest_overlap(obj) -> None:
    manager = CollisionManager()
    for name, mesh in bodies(obj):
        manager.add_object(name, mesh)
    contacts = rest_contacts(manager)
    assert not contacts, f"{obj.category}: bodies touch at rest: {sorted(contacts)}"
    for (na, a), (nb, b) in itertools.combinations(bodies(obj), 2):
        if np.all(a.bounds[0] < b.bounds[1]) and np.all(b.bounds[0] < a.bounds[1]):
            vol = intersection_volume(a, b)
            assert vol < 1e-9, f"{obj.category}: {na} and {nb} overlap by {vol:.3g} m^3 at rest"


def assert_fie_faces(obj) -> None:
    """Rigid FIEs: exactly the faces inside their tool's box. Jointed FIEs: a closed body whose
    grip (the tool's box) holds no face of the owner."""
    for part, fie in obj.all_fies:
        mesh = obj.base_mesh if part is None else part.mesh
        where = f"{obj.category}.{fie.name}"
        lo, hi = (np.asarray(v) for v in fie.extras["tool_bbox_m"])
        if fie.joint is not None:
            body = mesh.vertices[mesh.faces[fie.face_indices]].reshape(-1, 3)
            assert np.all(body.min(0) <= lo + 1e-6) and np.all(body.max(0) >= hi - 1e-6), f"{where}: the element does not hold its grip"
            assert np.isin(fie.extras["grip_faces"], fie.face_indices).all(), f"{where}: grip faces outside the element"
        faces = fie.face_indices if fie.joint is None else np.asarray(fie.extras["grip_faces"])
        verts = mesh.vertices[mesh.faces[faces]].reshape(-1, 3)
        assert np.all(verts >= lo - 1e-6) and np.all(verts <= hi + 1e-6), f"{where}: FIE faces outside the tool's box"
        others = np.setdiff1d(np.arange(len(mesh.faces)), fie.face_indices)
        cent = mesh.triangles_center[others]
        inside = np.all((cent > lo + 0.002) & (cent < hi - 0.002), axis=1)
        assert not inside.any(), f"{where}: {int(inside.sum())} non-FIE faces inside the tool's box"
        T = fie.T_obj_fie
        z = T[:3, 2]
        flux = (mesh.area_faces[faces, None] * mesh.face_normals[faces]).sum(0)
        assert flux @ z > 0, f"{where}: grasp z does not point out of the region"
        g = fie.grounding
        assert np.all(T[:3, 3] >= np.asarray(g.bbox_min) - 1e-6) and np.all(T[:3, 3] <= np.asarray(g.bbox_max) + 1e-6)


def free_to(obj, part_name, q_end, joint=None):
    """Free travel of a part against its own object, optionally with a replaced joint."""
    import dataclasses

    if joint is not None:
        parts = [dataclasses.replace(p, joint=joint) if p.name == part_name else p for p in obj.parts]
        obj = dataclasses.replace(obj, parts=parts)
    T = np.eye(4)
    return Sweeper(obj, part_name, object_obstacles(obj, part_name, T), T).free_to(q_end)


def opposite_edge_origin(part) -> np.ndarray:
    """The hinge origin mirrored to the part's other edge along its widest extent across the axis."""
    a, o = part.joint.axis_array, part.joint.origin_array
    lo, hi = part.mesh.bounds
    ext = np.where(np.abs(a) > 0.5, -1.0, hi - lo)  # extents across the axis
    k = int(np.argmax(ext))  # the panel's width direction
    out = o.copy()
    out[k] = lo[k] + hi[k] - o[k]
    return out
