"""Preview images of a whole scene (world frame): every object at given joint values, the floor and
the walls that do not stand between the camera and the room (ceiling cut away)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import trimesh

from funart.geometry import transform_points
from funart.render.camera import fit_camera, intrinsics
from funart.render.images import draw_segments, label_image, tile_images
from funart.render.objects import (
    AXIS_COLORS,
    box_corners,
    enclosing_bounds,
    joint_axis_segments,
    object_face_colors,
    posed_arrays,
    state_bounds,
)
from funart.render.raster import RGB, face_colors, raycast_arrays, shade
from funart.scene import SceneGraph

ROOM_COLORS: dict[str, RGB] = {"floor": (214, 204, 186), "wall": (236, 234, 226), "ceiling": (240, 240, 240)}


def _room_meshes_visible(scene: SceneGraph, eye: np.ndarray) -> tuple[list[trimesh.Trimesh], list[RGB]]:
    """Floor and the walls that do not stand between ``eye`` and the room (ceiling cut away)."""
    if scene.room is None:
        return [], []
    r = scene.room
    inside = {  # wall -> True when the eye is on the room side of it
        "wall_south": eye[1] > 0.0,
        "wall_north": eye[1] < r.size_y_m,
        "wall_west": eye[0] > 0.0,
        "wall_east": eye[0] < r.size_x_m,
    }
    meshes, colors = [], []
    for name, mesh in r.static_meshes().items():
        if name == "ceiling" or (name in inside and not inside[name]):
            continue
        meshes.append(mesh)
        colors.append(ROOM_COLORS["floor"] if name == "floor" else ROOM_COLORS["wall"])
    return meshes, colors


def scene_bounds(scene: SceneGraph) -> np.ndarray:
    """(2, 3) world bounds of the room interior, else of the objects at rest."""
    if scene.room is not None:
        r = scene.room
        return np.array([[0.0, 0.0, 0.0], [r.size_x_m, r.size_y_m, r.height_m]])
    pts = [transform_points(obj.T_world_obj, box_corners(state_bounds(obj))) for obj in scene.objects]
    return enclosing_bounds(pts, f"render_scene: scene {scene.name!r} has no room and no objects")


def render_scene(
    scene: SceneGraph,
    *,
    q: Mapping[str, Mapping[str, float]] | None = None,
    views: Sequence[tuple[float, float, float]] = ((-0.8, -1.0, 1.1), (0.8, 1.0, 1.1)),
    width: int = 480,
    height: int = 360,
    fov_x_deg: float = 60.0,
    draw_axes: bool = False,
) -> np.ndarray:
    """A row of views of a whole scene (world frame); walls between camera and room are cut away.

    q: per-object joint values {object name: {part name: value}}. views: directions from the
    scene centre towards the camera (default: from the south-west and the north-east, above).
    """
    q = q or {}
    K = intrinsics(width, height, fov_x_deg)
    bounds = scene_bounds(scene)
    focus = bounds.copy()
    focus[1, 2] = min(focus[1, 2], focus[0, 2] + 0.6 * (focus[1, 2] - focus[0, 2]))  # look at the lower room
    tiles = []
    obj_arrays: list[tuple[np.ndarray, np.ndarray]] = []
    obj_colors: list[np.ndarray] = []
    segments, seg_colors = [], []
    for obj in scene.objects:
        obj_arrays += posed_arrays(obj, q.get(obj.name), obj.T_world_obj)
        obj_colors += object_face_colors(obj)
        if draw_axes:
            for s in joint_axis_segments(obj, q.get(obj.name), obj.T_world_obj):
                segments.append([s.p0, s.p1])
                seg_colors.append(AXIS_COLORS[s.kind])
    for direction in views:
        T_wc = fit_camera(focus, direction, K, width, height, margin=1.0)
        room_m, room_c = _room_meshes_visible(scene, T_wc[:3, 3])
        arrays = obj_arrays + [(m.vertices, m.faces) for m in room_m]
        colors = obj_colors + [face_colors(m, c) for m, c in zip(room_m, room_c)]
        img = shade(raycast_arrays(arrays, K, T_wc, width, height), colors)
        if segments:
            img = draw_segments(img, np.array(segments), K, T_wc, seg_colors)
        tiles.append(label_image(img, scene.name))
    return tile_images(tiles, cols=len(tiles))


__all__ = ["ROOM_COLORS", "render_scene", "scene_bounds"]
