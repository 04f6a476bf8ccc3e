"""Preview images of one articulated object: colours by motion kind and FIE label, posed meshes,
joint-axis segments, and grids of views x joint states."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from funart.errors import InputError, listed
from funart.geometry import as_transform, transform_points
from funart.render.camera import VIEW_DIRECTIONS, fit_camera, intrinsics
from funart.render.images import draw_segments, label_image, tile_images
from funart.render.raster import RGB, raycast_arrays, shade
from funart.scene import ArticulatedObject

KIND_COLORS: dict[str, RGB] = {
    "base": (185, 185, 185),
    "fixed": (150, 150, 150),
    "rotational": (236, 140, 52),
    "prismatic": (66, 128, 222),
}
FIE_COLORS: dict[str, RGB] = {
    "handle": (34, 177, 76),
    "knob": (205, 55, 205),
    "button": (235, 200, 30),
    "switch": (30, 200, 205),
}
AXIS_COLORS: dict[str, RGB] = {"rotational": (215, 25, 28), "prismatic": (20, 40, 170)}


def open_value(joint) -> float:
    """The 'fully open' joint value: the limit of larger magnitude (pi for continuous joints)."""
    if joint.type == "continuous":
        return math.pi
    if joint.type == "fixed" or joint.lower is None:
        return 0.0
    return float(joint.upper if abs(joint.upper) >= abs(joint.lower) else joint.lower)


def default_states(obj: ArticulatedObject) -> tuple[list[dict[str, float]], list[str]]:
    """Rest, half open and fully open (every movable part at once), with their labels."""
    full = {p.name: open_value(p.joint) for p in obj.movable_parts}
    half = {k: 0.5 * v for k, v in full.items()}
    return [{}, half, full], ["rest", "half open", "open"]


def _shade_variant(rgb: RGB, k: int) -> np.ndarray:
    """Slightly different lightness per part index so neighbouring parts stay distinguishable."""
    f = 0.82 + 0.3 * ((k * 0.618034) % 1.0)
    return np.clip(np.asarray(rgb, np.float32) * f, 0, 255)


def object_face_colors(obj: ArticulatedObject) -> list[np.ndarray]:
    """(F, 3) float32 colours of the base mesh (if any) and each part mesh, in ``object_meshes`` order.

    Parts by motion kind (a slightly different shade per part), FIE regions by label.
    """
    out: list[np.ndarray] = []

    def colours(n_faces: int, rgb: np.ndarray, fies) -> np.ndarray:
        c = np.empty((n_faces, 3), np.float32)
        c[:] = rgb
        for fie in fies:
            if fie.face_indices is not None:
                c[fie.face_indices] = FIE_COLORS.get(fie.label, (255, 0, 0))
        return c

    if obj.base_mesh is not None:
        out.append(colours(len(obj.base_mesh.faces), np.asarray(KIND_COLORS["base"], np.float32), obj.base_fies))
    for k, part in enumerate(obj.parts):
        if part.mesh is not None:  # a jointed FIE cut out as a body (scene.bodies) keeps its FIE colour
            rgb = FIE_COLORS.get(part.label, (255, 0, 0)) if part.extras.get("fie_body") else _shade_variant(KIND_COLORS[part.kind], k)
            out.append(colours(len(part.mesh.faces), np.asarray(rgb, np.float32), part.fies))
    return out


def posed_arrays(obj: ArticulatedObject, q: Mapping[str, float] | None, T_world_obj: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices, faces) of the base and each part mesh at ``q``, in the frame of ``T_world_obj``."""
    def place(mesh: trimesh.Trimesh, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = np.asarray(mesh.vertices, dtype=np.float64)  # plain arrays: trimesh's tracked arrays are slow
        f = np.asarray(mesh.faces)
        return (v if np.array_equal(T, np.eye(4)) else v @ T[:3, :3].T + T[:3, 3]), f

    out = []
    if obj.base_mesh is not None:
        out.append(place(obj.base_mesh, T_world_obj))
    for part in obj.parts:
        if part.mesh is not None:
            out.append(place(part.mesh, T_world_obj @ obj.T_obj_part(part.name, q)))
    return out


def object_meshes(
    obj: ArticulatedObject, q: Mapping[str, float] | None = None, T_world_obj: np.ndarray | None = None
) -> tuple[list[trimesh.Trimesh], list[np.ndarray]]:
    """World-frame meshes of the base and every part at ``q`` with per-face colours.

    Parts are coloured by kind, FIE regions by label (``object_face_colors``). T_world_obj:
    defaults to identity (the object frame); pass ``obj.T_world_obj`` to place it in its scene.
    """
    T_w = as_transform(T_world_obj)
    meshes = [trimesh.Trimesh(v, f, process=False) for v, f in posed_arrays(obj, q, T_w)]
    return meshes, object_face_colors(obj)


@dataclass(frozen=True)
class AxisSegment:
    """A joint axis drawn as a segment (object or world frame, m): p0 = on the axis near the part."""

    part: str
    kind: str
    p0: np.ndarray
    p1: np.ndarray


def joint_axis_segments(
    obj: ArticulatedObject, q: Mapping[str, float] | None = None, T_world_obj: np.ndarray | None = None, min_length_m: float | None = None
) -> list[AxisSegment]:
    """One segment per movable part at state ``q``.

    Rotational: along the axis, centred on the point of the axis nearest the part's centroid,
    about 1.3 x the part's extent along the axis. Prismatic: from the part's centroid along +axis
    by the joint's span. Both at least ``min_length_m`` (default 12% of the object's size).
    """
    T_w = as_transform(T_world_obj)
    q = dict(q or {})
    if min_length_m is None:
        lo, hi = state_bounds(obj)
        min_length_m = 0.12 * float(np.linalg.norm(hi - lo))
    out: list[AxisSegment] = []
    for part in obj.movable_parts:
        j = part.joint
        T_parent = np.eye(4) if j.parent == "base" else obj.T_obj_part(j.parent, q)
        axis, origin = j.axis_array, j.origin_array
        verts = part.mesh.vertices if part.mesh is not None else origin[None]
        centroid = verts.mean(0)
        if part.kind == "rotational":
            t_c = float((centroid - origin) @ axis)
            proj = verts @ axis
            half = max(0.65 * float(proj.max() - proj.min()), min_length_m / 2)
            p0, p1 = origin + (t_c - half) * axis, origin + (t_c + half) * axis
        else:
            span = (j.upper - j.lower) if j.limits else 0.0
            sign = 1.0 if open_value(j) >= 0 else -1.0
            T_part = obj.T_obj_part(part.name, q)
            start = T_part[:3, :3] @ centroid + T_part[:3, 3]
            start = np.linalg.inv(T_parent)[:3, :3] @ (start - T_parent[:3, 3])  # back to the parent rest frame
            p0, p1 = start, start + sign * max(span, min_length_m) * axis
        T = T_w @ T_parent
        out.append(AxisSegment(part.name, part.kind, T[:3, :3] @ p0 + T[:3, 3], T[:3, :3] @ p1 + T[:3, 3]))
    return out


def box_corners(bounds: np.ndarray) -> np.ndarray:
    """(8, 3) corners of (2, 3) axis-aligned bounds."""
    return np.array([[bounds[i][0], bounds[j][1], bounds[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def enclosing_bounds(point_sets: Sequence[np.ndarray], empty: str) -> np.ndarray:
    """(2, 3) axis-aligned bounds of (N_i, 3) point sets; InputError ``empty`` when there are none."""
    if not point_sets:
        raise InputError(empty)
    p = np.concatenate(point_sets)
    return np.stack([p.min(0), p.max(0)])


def state_bounds(obj: ArticulatedObject, states: Sequence[Mapping[str, float]] = ({},)) -> np.ndarray:
    """(2, 3) object-frame bounds enclosing the object at every state (from posed part boxes)."""
    pts = []
    if obj.base_mesh is not None:
        pts.append(box_corners(obj.base_mesh.bounds))
    part_corners = {p.name: box_corners(p.mesh.bounds) for p in obj.parts if p.mesh is not None}
    for q in states:
        pts += [transform_points(obj.T_obj_part(name, q), c) for name, c in part_corners.items()]
    return enclosing_bounds(pts, f"render: object {obj.name!r} has no geometry")


def render_object_states(
    obj: ArticulatedObject,
    states: Sequence[Mapping[str, float]] | None = None,
    *,
    labels: Sequence[str] | None = None,
    views: Sequence[str | tuple[float, float, float]] = ("front_left",),
    width: int = 320,
    height: int = 240,
    fov_x_deg: float = 50.0,
    draw_axes: bool = True,
    extra_segments: Sequence[tuple[np.ndarray, RGB]] = (),
    title: str | None = None,
) -> np.ndarray:
    """A grid image of ``obj`` (object frame) at several joint states: rows = views, columns = states.

    states: joint values per state (missing parts at 0); default rest / half open / open.
    views: names from ``VIEW_DIRECTIONS`` or directions (target -> camera) in the object frame.
    extra_segments: (N, 2, 3) object-frame segments and their colour (e.g. predicted axes),
    drawn in every tile.
    """
    if states is None:
        states, default_labels = default_states(obj)
        labels = labels or default_labels
    states = [dict(s) for s in states]
    if not states:
        raise InputError("render_object_states: no states to render")
    labels = list(labels) if labels is not None else [f"state {i}" for i in range(len(states))]
    if len(labels) != len(states):
        raise InputError(f"render_object_states: {len(states)} states but {len(labels)} labels")
    K = intrinsics(width, height, fov_x_deg)
    bounds = state_bounds(obj, states)
    min_length = 0.12 * float(np.linalg.norm(bounds[1] - bounds[0]))
    colors = object_face_colors(obj)
    posed = [posed_arrays(obj, q, np.eye(4)) for q in states]
    tiles = []
    for view in views:
        if isinstance(view, str) and view not in VIEW_DIRECTIONS:
            raise InputError(f"render_object_states: unknown view {view!r}, expected one of {listed(VIEW_DIRECTIONS)}")
        direction = VIEW_DIRECTIONS[view] if isinstance(view, str) else view
        T_wc = fit_camera(bounds, direction, K, width, height)
        for q, arrays, label in zip(states, posed, labels):
            img = shade(raycast_arrays(arrays, K, T_wc, width, height), colors)
            if draw_axes:
                segs = joint_axis_segments(obj, q, min_length_m=min_length)
                if segs:
                    img = draw_segments(img, np.array([[s.p0, s.p1] for s in segs]), K, T_wc, [AXIS_COLORS[s.kind] for s in segs])
            for seg, col in extra_segments:
                img = draw_segments(img, seg, K, T_wc, col)
            text = label if title is None else f"{title}: {label}"
            tiles.append(label_image(img, text))
    return tile_images(tiles, cols=len(states))


__all__ = ["AXIS_COLORS", "FIE_COLORS", "KIND_COLORS", "AxisSegment", "box_corners", "default_states", "enclosing_bounds", "joint_axis_segments",
           "object_face_colors", "object_meshes", "open_value", "posed_arrays", "render_object_states", "state_bounds"]
