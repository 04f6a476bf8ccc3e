"""Headless CPU preview renderer: ray-cast meshes (``funart.raycast``, open3d), Lambert shading,
PNG via Pillow.

Camera convention (OpenCV): ``T_world_cam`` (4, 4) maps camera coordinates into the world;
camera x points right, y down, z forward (the viewing direction). ``K`` (3, 3) is a pinhole
intrinsic matrix in pixels; pixel (u, v) = (column, row), pixel centres at +0.5.

Images are (H, W, 3) uint8 RGB. Nothing here needs a display or a GPU; open3d and Pillow are
imported lazily so importing this package is cheap.

Colours: parts by motion kind (``KIND_COLORS``), FIE regions by label (``FIE_COLORS``), joint
axes as 3D segments projected into the image (red: rotational, blue: prismatic), drawn on top.

Modules: ``camera`` (poses, intrinsics, pixel rays), ``raster`` (hits and shading of meshes),
``images`` (overlays, labels, grids, PNG), ``objects`` (one object at joint states), ``scene``
(a whole scene).
"""

from funart.render.camera import VIEW_DIRECTIONS, fit_camera, intrinsics, look_at, project
from funart.render.images import draw_segments, label_image, save_png, tile_images
from funart.render.objects import (
    AXIS_COLORS,
    FIE_COLORS,
    KIND_COLORS,
    AxisSegment,
    default_states,
    joint_axis_segments,
    object_face_colors,
    object_meshes,
    open_value,
    render_object_states,
    state_bounds,
)
from funart.render.raster import BACKGROUND, RayHits, raycast, raycast_arrays, render_meshes, shade
from funart.render.scene import ROOM_COLORS, render_scene, scene_bounds

__all__ = [
    "AXIS_COLORS",
    "BACKGROUND",
    "FIE_COLORS",
    "KIND_COLORS",
    "ROOM_COLORS",
    "VIEW_DIRECTIONS",
    "AxisSegment",
    "RayHits",
    "default_states",
    "draw_segments",
    "fit_camera",
    "intrinsics",
    "joint_axis_segments",
    "label_image",
    "look_at",
    "object_face_colors",
    "object_meshes",
    "open_value",
    "project",
    "raycast",
    "raycast_arrays",
    "render_meshes",
    "render_object_states",
    "render_scene",
    "save_png",
    "scene_bounds",
    "shade",
    "state_bounds",
    "tile_images",
]
