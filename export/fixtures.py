"""Small hand-built articulated objects for tests, benchmarks and examples of the exporters.

Built from the data model with trimesh boxes and manifold3d booleans, so every part mesh is
watertight. Object frame: metres, Z up, front faces -Y, origin at the footprint centre on the
floor (``../shared/CONVENTIONS.md``). These are not the procedural asset library
(``funart.procgen``); they are the fixed shapes the export tests reason about by hand.
"""

from __future__ import annotations

import numpy as np
import trimesh

from funart.geometry import as_transform, frame_from_xz, make_transform, rotation_between
from funart.scene import ArticulatedObject, FunctionalElement, Joint, Part, Room, SceneGraph


def box(lo, hi) -> trimesh.Trimesh:
    """Axis-aligned watertight box between corners ``lo`` and ``hi`` (3,) m."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi - lo, transform=make_transform(translation=(lo + hi) / 2))


def _union(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    return trimesh.boolean.union(meshes, engine="manifold")


def _difference(a: trimesh.Trimesh, b: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    return trimesh.boolean.difference([a, *b], engine="manifold")


def _faces_in_box(mesh: trimesh.Trimesh, lo, hi) -> np.ndarray:
    """(M,) int64 indices of the faces whose centroid lies inside the box [lo, hi]."""
    c = mesh.triangles_center
    inside = np.all((c >= np.asarray(lo) - 1e-9) & (c <= np.asarray(hi) + 1e-9), axis=1)
    return np.flatnonzero(inside).astype(np.int64)


def demo_cabinet(name: str = "cab", with_knob: bool = True, T_world_obj: np.ndarray | None = None) -> ArticulatedObject:
    """A 0.6 x 0.5 x 0.8 m cabinet: a hinged door with a bar handle, a drawer with a handle, a knob.

    Carcass: 18 mm panels, open front, a lower compartment (door) and an upper one (drawer).
    door: revolute about -Z through its front-left edge, range [0, pi/2] (opens outward), 2 mm
    behind-gap to the carcass; handle: a bar on two standoffs (a 15 mm gap CoACD must not fill).
    drawer: prismatic along -Y, range [0, 0.4] m, 3-4 mm clearance in its compartment.
    knob (optional): a continuous dial on the top panel, axis +Z.
    """
    W, D, H, t = 0.6, 0.5, 0.8, 0.018
    x0, x1, y0, y1 = -W / 2, W / 2, -D / 2, D / 2
    z_div = 0.582  # bottom of the divider between the compartments
    carcass = _difference(
        box((x0, y0, 0.0), (x1, y1, H)),
        [
            box((x0 + t, y0 - 0.01, t), (x1 - t, y1 - t, z_div)),  # lower compartment, open front
            box((x0 + t, y0 - 0.01, z_div + t), (x1 - t, y1 - t, H - t)),  # upper compartment
        ],
    )

    # door: slab in front of the carcass plus a bar handle on two standoffs
    gap = 0.002
    dy0, dy1 = y0 - gap - t, y0 - gap  # slab y range
    hx = x1 - 0.07  # handle x position
    handle_lo, handle_hi = (hx - 0.01, dy0 - 0.035, 0.24), (hx + 0.01, dy0 + 1e-4, 0.42)
    door_mesh = _union(
        [
            box((x0 + gap, dy0, t + gap), (x1 - gap, dy1, z_div - gap)),
            box((hx - 0.01, dy0 - 0.02, 0.25), (hx + 0.01, dy0 + 1e-3, 0.27)),  # standoffs
            box((hx - 0.01, dy0 - 0.02, 0.39), (hx + 0.01, dy0 + 1e-3, 0.41)),
            box((hx - 0.01, dy0 - 0.035, 0.24), (hx + 0.01, dy0 - 0.02, 0.42)),  # bar
        ]
    )
    handle_faces = _faces_in_box(door_mesh, handle_lo, handle_hi)
    door = Part(
        name="door",
        label="door",
        joint=Joint("revolute", axis=(0.0, 0.0, -1.0), origin=(x0 + gap, dy0, 0.3), lower=0.0, upper=np.pi / 2),
        mesh=door_mesh,
        fies=[
            FunctionalElement(
                "door_handle", "handle", face_indices=handle_faces,
                T_obj_fie=frame_from_xz((0, 0, 1), (0, -1, 0), (hx, dy0 - 0.0275, 0.33)),
            )
        ],
    )

    # drawer: an open box behind a front panel, with a small bar handle
    zc0, zc1 = z_div + t, H - t  # upper compartment z range
    front = box((x0 + gap, dy0, zc0 - t / 2 + gap), (x1 - gap, dy1, H - gap))
    body_lo, body_hi = (x0 + t + 0.004, dy1, zc0 + 0.003), (x1 - t - 0.004, y1 - t - 0.008, zc1 - 0.025)
    drawer_box = _difference(box(body_lo, body_hi), [box((body_lo[0] + 0.012, dy1 + 0.012, body_lo[2] + 0.012), (body_hi[0] - 0.012, body_hi[1] - 0.012, H))])
    zh = (zc0 + H) / 2
    dh_lo, dh_hi = (-0.1, dy0 - 0.03, zh - 0.01), (0.1, dy0 + 1e-4, zh + 0.01)
    drawer_mesh = _union(
        [
            front,
            drawer_box,
            box((-0.09, dy0 - 0.02, zh - 0.01), (-0.07, dy0 + 1e-3, zh + 0.01)),
            box((0.07, dy0 - 0.02, zh - 0.01), (0.09, dy0 + 1e-3, zh + 0.01)),
            box((-0.1, dy0 - 0.03, zh - 0.01), (0.1, dy0 - 0.02, zh + 0.01)),
        ]
    )
    drawer = Part(
        name="drawer",
        label="drawer",
        joint=Joint("prismatic", axis=(0.0, -1.0, 0.0), origin=(0.0, 0.0, zh), lower=0.0, upper=0.4),
        mesh=drawer_mesh,
        fies=[
            FunctionalElement(
                "drawer_handle", "handle", face_indices=_faces_in_box(drawer_mesh, dh_lo, dh_hi),
                T_obj_fie=frame_from_xz((1, 0, 0), (0, -1, 0), (0.0, dy0 - 0.025, zh)),
            )
        ],
    )
    parts = [door, drawer]
    if with_knob:
        knob_mesh = trimesh.creation.cylinder(radius=0.025, height=0.02, sections=24, transform=make_transform(translation=(0.2, 0.0, H + 0.011)))
        parts.append(
            Part(
                name="knob",
                label="knob",
                joint=Joint("continuous", axis=(0.0, 0.0, 1.0), origin=(0.2, 0.0, H)),
                mesh=knob_mesh,
                fies=[FunctionalElement("knob_grip", "knob", face_indices=np.arange(len(knob_mesh.faces)),
                                        T_obj_fie=frame_from_xz((1, 0, 0), (0, 0, 1), (0.2, 0.0, H + 0.011)))],
            )
        )
    return ArticulatedObject(
        name=name, category="cabinet", base_mesh=carcass, parts=parts,
        T_world_obj=as_transform(T_world_obj),
        source={"generator": "funart.export.fixtures.demo_cabinet"},
    )


def tilted_flap(name: str = "flap_box", axis=(1.0, 0.35, 0.2), T_world_obj: np.ndarray | None = None) -> ArticulatedObject:
    """A 0.3 m box with a thin flap hinged on an arbitrary tilted ``axis`` (normalised here).

    The flap is a slab above the box top, rotated so its hinge edge runs along ``axis`` through
    a point above (0, 0.15, 0.3); range [-0.3, 1.2] rad. Used to test tilted axes across formats.
    """
    a = np.asarray(axis, float)
    a /= np.linalg.norm(a)
    base = box((-0.15, -0.15, 0.0), (0.15, 0.15, 0.3))
    R = rotation_between(np.array([1.0, 0.0, 0.0]), a)
    slab = box((-0.1, -0.2, 0.0), (0.1, 0.0, 0.01)).apply_transform(make_transform(R))
    origin = np.array([0.0, 0.15, 0.305 - slab.bounds[0, 2]])  # lowest flap point 5 mm above the box
    slab.apply_translation(origin)
    flap = Part(
        name="flap",
        label="flap",
        joint=Joint("revolute", axis=tuple(a), origin=tuple(origin), lower=-0.3, upper=1.2),
        mesh=slab,
    )
    return ArticulatedObject(
        name=name, category="box", base_mesh=base, parts=[flap],
        T_world_obj=as_transform(T_world_obj),
        source={"generator": "funart.export.fixtures.tilted_flap"},
    )


def demo_scene(name: str = "demo_room", with_knob: bool = True) -> SceneGraph:
    """A 3 x 2.5 m room: the demo cabinet with its back 2 cm off the north wall (front facing
    into the room, -Y) and the tilted-flap box turned 30 deg about Z in the middle."""
    T_cab = make_transform(translation=(1.0, 2.5 - 0.27, 0.0))
    yaw = np.deg2rad(30.0)
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    T_flap = make_transform(Rz, (2.2, 1.0, 0.0))
    return SceneGraph(
        name=name,
        objects=[demo_cabinet("cab", with_knob=with_knob, T_world_obj=T_cab), tilted_flap("flapbox", T_world_obj=T_flap)],
        room=Room(3.0, 2.5),
    )
