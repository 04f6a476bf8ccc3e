"""Hand-made articulated objects built from boxes, with their exact collision hulls.

A box assembly needs no convex decomposition: every box is one hull. The object frame follows
the conventions (m, Z up, front faces -Y, origin at the footprint centre on the floor).
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

from funart.export.collision import CollisionResult, SceneCollision
from funart.geometry import make_transform
from funart.scene import ArticulatedObject, Joint, Part, Room, SceneGraph, Scores

W, D, H, T = 0.6, 0.5, 0.8, 0.018  # cabinet width, depth, height, panel thickness
GAP = 0.002


def box(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi - lo, transform=make_transform(translation=(lo + hi) / 2))


def carcass_boxes() -> list[trimesh.Trimesh]:
    """Open-front carcass: bottom, top, left, right, back panels and a divider at z = 0.4."""
    x0, x1, y0, y1 = -W / 2, W / 2, -D / 2, D / 2
    return [
        box((x0, y0, 0.0), (x1, y1, T)),  # bottom
        box((x0, y0, H - T), (x1, y1, H)),  # top
        box((x0, y0, T), (x0 + T, y1, H - T)),  # left
        box((x1 - T, y0, T), (x1, y1, H - T)),  # right
        box((x0 + T, y1 - T, T), (x1 - T, y1, H - T)),  # back
        box((x0 + T, y0, 0.4 - T / 2), (x1 - T, y1 - T, 0.4 + T / 2)),  # divider
    ]


def door_boxes() -> list[trimesh.Trimesh]:
    """Door slab in front of the lower compartment (2 mm in front of the carcass)."""
    y = -D / 2 - GAP
    return [box((-W / 2 + GAP, y - T, T + GAP), (W / 2 - GAP, y, 0.4 - T / 2 - GAP))]


DOOR_HINGE = (-W / 2 + GAP, -D / 2 - GAP - T, 0.2)  # front-left vertical edge of the door
DOOR_JOINT = Joint("revolute", axis=(0.0, 0.0, -1.0), origin=DOOR_HINGE, lower=0.0, upper=math.pi / 2)


def drawer_boxes() -> list[trimesh.Trimesh]:
    """Drawer in the upper compartment: front panel plus an open box, 4 mm clearance."""
    x0, x1 = -W / 2 + T + 0.004, W / 2 - T - 0.004
    y_front = -D / 2 - GAP
    yb = D / 2 - T - 0.01
    z0, z1 = 0.4 + T / 2 + 0.004, H - T - 0.02
    t = 0.012
    return [
        box((-W / 2 + GAP, y_front - T, 0.4 + GAP), (W / 2 - GAP, y_front, H - GAP)),  # front
        box((x0, y_front, z0), (x1, yb, z0 + t)),  # bottom
        box((x0, y_front, z0 + t), (x0 + t, yb, z1)),  # left
        box((x1 - t, y_front, z0 + t), (x1, yb, z1)),  # right
        box((x0 + t, yb - t, z0 + t), (x1 - t, yb, z1)),  # back
    ]


DRAWER_JOINT = Joint("prismatic", axis=(0.0, -1.0, 0.0), origin=(0.0, 0.0, 0.6), lower=0.0, upper=0.35)


def assemble(name: str, base: list[trimesh.Trimesh], parts: list[tuple[str, str, Joint, list[trimesh.Trimesh]]],
             T_world_obj=None, scores: dict[str, Scores] | None = None) -> tuple[ArticulatedObject, dict]:
    """An object whose meshes are the concatenated boxes, and its collision results."""
    scores = scores or {}
    obj = ArticulatedObject(
        name=name, category="cabinet", base_mesh=trimesh.util.concatenate(base),
        parts=[Part(p, label, j, mesh=trimesh.util.concatenate(b), scores=scores.get(p)) for p, label, j, b in parts],
        T_world_obj=np.eye(4) if T_world_obj is None else T_world_obj,
    )
    results = {(name, "base"): CollisionResult(list(base), "none")}
    for p, _, _, b in parts:
        results[(name, p)] = CollisionResult(list(b), "none")
    return obj, results


def cabinet(name: str = "cab", door: Joint = DOOR_JOINT, drawer: Joint = DRAWER_JOINT, T_world_obj=None, scores=None):
    return assemble(name, carcass_boxes(), [("door", "door", door, door_boxes()), ("drawer", "drawer", drawer, drawer_boxes())], T_world_obj, scores)


def scene_of(*objects_and_results, room: Room | None = None, name: str = "test_scene") -> tuple[SceneGraph, SceneCollision]:
    objs, results = [], {}
    for obj, res in objects_and_results:
        objs.append(obj)
        results.update(res)
    return SceneGraph(name, objs, room=room), SceneCollision(dict(results))


# ------------------------------------------------------------------------------------------------
# inline MjSpec models (no exporter): the naming contract built by hand
# ------------------------------------------------------------------------------------------------
def add_box_geom(spec, body, name: str, lo, hi) -> None:
    """A mesh geom ``name`` (a box between ``lo`` and ``hi``, body frame) on ``body``."""
    import mujoco

    b = box(lo, hi)
    mesh = spec.add_mesh()
    mesh.name = name
    mesh.uservert = b.vertices.ravel().tolist()
    mesh.userface = b.faces.ravel().tolist()
    g = body.add_geom()
    g.name = name
    g.type = mujoco.mjtGeom.mjGEOM_MESH
    g.meshname = name


def new_spec():
    import mujoco

    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    return spec


def add_base(spec, obj: str, boxes, pos=(0.0, 0.0, 0.0)):
    body = spec.worldbody.add_body()
    body.name = f"{obj}__base"
    body.pos = list(pos)
    for i, (lo, hi) in enumerate(boxes):
        add_box_geom(spec, body, f"{obj}__base__hull{i}", lo, hi)
    return body


def add_part(spec, parent, obj: str, part: str, kind: str, axis, origin, boxes):
    """A part body with a hinge/slide joint ``{obj}__{part}`` and box hulls (frames = object frame)."""
    import mujoco

    body = parent.add_body()
    body.name = f"{obj}__{part}"
    if kind != "fixed":
        j = body.add_joint()
        j.name = f"{obj}__{part}"
        j.type = mujoco.mjtJoint.mjJNT_SLIDE if kind == "slide" else mujoco.mjtJoint.mjJNT_HINGE
        j.axis = list(axis)
        j.pos = list(origin)
    for i, (lo, hi) in enumerate(boxes):
        add_box_geom(spec, body, f"{obj}__{part}__hull{i}", lo, hi)
    body.explicitinertial = True
    body.mass = 1.0
    body.inertia = [0.01, 0.01, 0.01]
    return body


def add_room_box(spec, key: str, lo, hi) -> None:
    import mujoco

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    g = spec.worldbody.add_geom()
    g.name = f"room__{key}"
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.pos = ((lo + hi) / 2).tolist()
    g.size = ((hi - lo) / 2).tolist()
