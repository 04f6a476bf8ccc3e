"""Headless CPU preview renderer: ray-cast meshes with open3d, Lambert shading, PNG via Pillow.

Camera convention (OpenCV): ``T_world_cam`` (4, 4) maps camera coordinates into the world;
camera x points right, y down, z forward (the viewing direction). ``K`` (3, 3) is a pinhole
intrinsic matrix in pixels; pixel (u, v) = (column, row), pixel centres at +0.5.

Images are (H, W, 3) uint8 RGB. Nothing here needs a display or a GPU; open3d is imported
lazily so importing this module is cheap.

Colours: parts by motion kind (``KIND_COLORS``), FIE regions by label (``FIE_COLORS``), joint
axes as 3D segments projected into the image (red: rotational, blue: prismatic), drawn on top.
"""

from __future__ import annotations

import io
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from funart.errors import InputError
from funart.fsio import atomic_write_bytes
from funart.scene import ArticulatedObject, SceneGraph

log = logging.getLogger(__name__)

RGB = tuple[int, int, int]

BACKGROUND: RGB = (255, 255, 255)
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
ROOM_COLORS: dict[str, RGB] = {"floor": (214, 204, 186), "wall": (236, 234, 226), "ceiling": (240, 240, 240)}

# Viewing directions (from the target towards the camera, object frame: front faces -Y).
VIEW_DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "front": (0.0, -1.0, 0.3),
    "front_left": (-0.6, -1.0, 0.55),
    "front_right": (0.6, -1.0, 0.55),
    "left": (-1.0, 0.0, 0.35),
    "right": (1.0, 0.0, 0.35),
    "back": (0.0, 1.0, 0.35),
    "top": (0.0, -0.35, 1.0),
}


# ------------------------------------------------------------------------------------------------
# camera helpers
# ------------------------------------------------------------------------------------------------
def look_at(eye: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) T_world_cam of a camera at ``eye`` looking at ``target`` (OpenCV: x right, y down, z forward).

    ``up`` is the world direction that appears up in the image; when it is parallel to the
    viewing direction, world +Y (or +X) is used instead.
    """
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    if not np.linalg.norm(z) > 1e-12:
        raise ValueError(f"look_at: eye {eye.tolist()} and target coincide")
    z /= np.linalg.norm(z)
    up_v = np.asarray(up, dtype=np.float64)
    x = np.cross(z, up_v)
    if np.linalg.norm(x) < 1e-9:
        for alt in ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0)):
            x = np.cross(z, alt)
            if np.linalg.norm(x) > 1e-9:
                break
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def intrinsics(width: int, height: int, fov_x_deg: float = 50.0) -> np.ndarray:
    """(3, 3) pinhole K with square pixels, horizontal field of view ``fov_x_deg``, centred."""
    f = (width / 2.0) / math.tan(math.radians(fov_x_deg) / 2.0)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


def fit_camera(
    bounds: np.ndarray, direction: Sequence[float], K: np.ndarray, width: int, height: int, margin: float = 1.08
) -> np.ndarray:
    """T_world_cam looking at the centre of ``bounds`` (2, 3) from ``direction``, fitting its bounding sphere."""
    bounds = np.asarray(bounds, dtype=np.float64)
    centre = bounds.mean(0)
    radius = max(float(np.linalg.norm(bounds[1] - bounds[0])) / 2.0, 1e-3)
    half_fov = min(math.atan((width / 2.0) / K[0, 0]), math.atan((height / 2.0) / K[1, 1]))
    dist = margin * radius / math.sin(half_fov)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    return look_at(centre + dist * d, centre)


def project(points_world: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) pixel coordinates and (N,) depths (camera z, m) of (N, 3) world points."""
    T_cam_world = np.linalg.inv(T_world_cam)
    p = np.asarray(points_world, dtype=np.float64) @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (p[:, :2] / z[:, None]) * np.array([K[0, 0], K[1, 1]]) + np.array([K[0, 2], K[1, 2]])
    return uv, z


# ------------------------------------------------------------------------------------------------
# ray casting
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RayHits:
    """Per-pixel first hits of a ray cast.

    depth: (H, W) float32 distance along the ray (m; inf where nothing is hit).
    mesh_index: (H, W) int32 index into the mesh list (-1: background).
    face_index: (H, W) int64 face of that mesh (-1: background).
    normal: (H, W, 3) float32 unit face normal (world frame; zero on background).
    ray_dirs: (H, W, 3) float32 unit ray directions (world frame).
    """

    depth: np.ndarray
    mesh_index: np.ndarray
    face_index: np.ndarray
    normal: np.ndarray
    ray_dirs: np.ndarray


def _rays(K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W, 6) float32 rays [origin, unit direction] through pixel centres."""
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    d = d_cam @ T_world_cam[:3, :3].T
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    o = np.broadcast_to(T_world_cam[:3, 3], d.shape)
    return np.concatenate([o, d], axis=-1).astype(np.float32)


def raycast(meshes: Sequence[trimesh.Trimesh], K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int) -> RayHits:
    """Cast one ray per pixel against world-frame ``meshes``; see ``RayHits``."""
    return raycast_arrays([(None, None) if m is None else (m.vertices, m.faces) for m in meshes], K, T_world_cam, width, height)


def raycast_arrays(
    meshes: Sequence[tuple[np.ndarray | None, np.ndarray | None]], K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int
) -> RayHits:
    """``raycast`` on (vertices (V, 3), faces (F, 3)) pairs (world frame); (None, None) is skipped."""
    import open3d as o3d  # heavy: imported on first use

    _check_camera(K, T_world_cam, width, height)
    scene = o3d.t.geometry.RaycastingScene()
    id_to_index: dict[int, int] = {}
    for i, (vertices, faces) in enumerate(meshes):
        if vertices is None or faces is None or len(faces) == 0:
            continue
        gid = scene.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)),
        )
        id_to_index[int(gid)] = i
    rays = _rays(K, T_world_cam, width, height)
    if not id_to_index:
        return RayHits(
            np.full((height, width), np.inf, np.float32),
            np.full((height, width), -1, np.int32),
            np.full((height, width), -1, np.int64),
            np.zeros((height, width, 3), np.float32),
            rays[..., 3:],
        )
    out = scene.cast_rays(o3d.core.Tensor(rays))
    t_hit = out["t_hit"].numpy()
    hit = np.isfinite(t_hit)
    gids = out["geometry_ids"].numpy().astype(np.int64)
    lut = np.full(max(id_to_index) + 2, -1, np.int32)
    for gid, idx in id_to_index.items():
        lut[gid] = idx
    mesh_index = np.where(hit, lut[np.where(hit, gids, len(lut) - 1)], -1).astype(np.int32)
    face_index = np.where(hit, out["primitive_ids"].numpy().astype(np.int64), -1)
    normal = np.where(hit[..., None], out["primitive_normals"].numpy(), 0.0).astype(np.float32)
    return RayHits(t_hit.astype(np.float32), mesh_index, face_index, normal, rays[..., 3:])


def _check_camera(K: np.ndarray, T_world_cam: np.ndarray, width: int, height: int) -> None:
    K = np.asarray(K)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"render: K must be a finite (3, 3) intrinsic matrix with positive focal lengths, got {K.tolist()}")
    T = np.asarray(T_world_cam)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"render: T_world_cam must be a finite (4, 4) transform, got shape {T.shape}")
    if not (isinstance(width, (int, np.integer)) and isinstance(height, (int, np.integer)) and width > 0 and height > 0):
        raise InputError(f"render: width and height must be positive integers, got {width!r} x {height!r}")


def _face_colors(mesh: trimesh.Trimesh, color) -> np.ndarray:
    c = np.asarray(color, dtype=np.float32)
    if c.shape == (3,):
        return np.broadcast_to(c, (len(mesh.faces), 3))
    if c.shape == (len(mesh.faces), 3):
        return c
    raise InputError(f"render: a colour must be an rgb triple or one rgb per face ({len(mesh.faces)}, 3), got shape {c.shape}")


def shade(hits: RayHits, face_colors: Sequence[np.ndarray], background: RGB = BACKGROUND) -> np.ndarray:
    """(H, W, 3) uint8: two-sided Lambert shading of ``hits`` with per-mesh per-face colours.

    Light: a head light along the rays (weight 0.55) plus a sky light from +Z (0.25), ambient 0.3.
    """
    h, w = hits.depth.shape
    img = np.empty((h, w, 3), np.float32)
    img[:] = np.asarray(background, np.float32)
    hit = hits.mesh_index >= 0
    if not hit.any():
        return img.astype(np.uint8)
    offsets = np.cumsum([0] + [len(c) for c in face_colors])
    table = np.concatenate([np.asarray(c, np.float32) for c in face_colors]) if face_colors else np.zeros((0, 3), np.float32)
    idx = offsets[hits.mesh_index[hit]] + hits.face_index[hit]
    base = table[idx]
    n = hits.normal[hit]
    head = np.abs(np.einsum("ij,ij->i", n, hits.ray_dirs[hit]))
    sky = np.abs(n[:, 2])
    intensity = 0.3 + 0.55 * head + 0.25 * sky
    img[hit] = np.clip(base * intensity[:, None], 0, 255)
    return img.astype(np.uint8)


def render_meshes(
    meshes: Sequence[trimesh.Trimesh],
    colors: Sequence,
    K: np.ndarray,
    T_world_cam: np.ndarray,
    width: int,
    height: int,
    background: RGB = BACKGROUND,
) -> np.ndarray:
    """(H, W, 3) uint8 image of world-frame ``meshes``.

    colors[i]: an rgb triple (0-255) for mesh i, or an (F_i, 3) array of per-face colours.
    """
    if len(colors) != len(meshes):
        raise InputError(f"render_meshes: {len(meshes)} meshes but {len(colors)} colours")
    hits = raycast(meshes, K, T_world_cam, width, height)
    return shade(hits, [_face_colors(m, c) for m, c in zip(meshes, colors)], background)


# ------------------------------------------------------------------------------------------------
# 2D overlays
# ------------------------------------------------------------------------------------------------
def draw_segments(
    image: np.ndarray,
    segments_world: np.ndarray,
    K: np.ndarray,
    T_world_cam: np.ndarray,
    colors: RGB | Sequence[RGB] = (215, 25, 28),
    width_px: int = 2,
    near_m: float = 1e-3,
) -> np.ndarray:
    """Draw (N, 2, 3) world-frame segments on a copy of ``image`` (clipped at the near plane).

    Each segment gets a dot at its first end point (a joint origin, by convention).
    """
    from PIL import Image, ImageDraw

    seg = np.asarray(segments_world, dtype=np.float64).reshape(-1, 2, 3)
    if len(seg) == 0:
        return image.copy()
    cols = [tuple(colors)] * len(seg) if np.asarray(colors).ndim == 1 else [tuple(c) for c in colors]  # type: ignore[arg-type]
    if len(cols) != len(seg):
        raise InputError(f"draw_segments: {len(seg)} segments but {len(cols)} colours")
    T_cam_world = np.linalg.inv(T_world_cam)
    cam = seg @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]  # [N, 2, 3] camera frame
    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil)
    for (a, b), col in zip(cam, cols):
        if a[2] < near_m and b[2] < near_m:
            continue
        if a[2] < near_m or b[2] < near_m:  # clip to the near plane
            t = (near_m - a[2]) / (b[2] - a[2])
            clipped = a + t * (b - a)
            a, b = (clipped, b) if a[2] < near_m else (a, clipped)
        pa = (a[:2] / a[2]) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
        pb = (b[:2] / b[2]) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
        draw.line([tuple(pa), tuple(pb)], fill=tuple(int(c) for c in col), width=width_px)
        r = width_px + 1
        draw.ellipse([pa[0] - r, pa[1] - r, pa[0] + r, pa[1] + r], fill=tuple(int(c) for c in col))
    return np.asarray(pil)


def label_image(image: np.ndarray, text: str, color: RGB = (30, 30, 30)) -> np.ndarray:
    """A copy of ``image`` with ``text`` in its top-left corner."""
    from PIL import Image, ImageDraw

    pil = Image.fromarray(image)
    ImageDraw.Draw(pil).text((4, 3), text, fill=color)
    return np.asarray(pil)


def tile_images(images: Sequence[np.ndarray], cols: int, pad: int = 2, background: RGB = (120, 120, 120)) -> np.ndarray:
    """Images of one size in a grid of ``cols`` columns (row-major), separated by ``pad`` pixels."""
    if not images:
        raise InputError("tile_images: no images")
    h, w = images[0].shape[:2]
    if any(im.shape[:2] != (h, w) for im in images):
        raise InputError("tile_images: images differ in size")
    cols = max(1, min(cols, len(images)))
    rows = math.ceil(len(images) / cols)
    out = np.empty((rows * h + (rows + 1) * pad, cols * w + (cols + 1) * pad, 3), np.uint8)
    out[:] = background
    for k, im in enumerate(images):
        r, c = divmod(k, cols)
        y, x = pad + r * (h + pad), pad + c * (w + pad)
        out[y : y + h, x : x + w] = im[..., :3]
    return out


def save_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an (H, W, 3) uint8 image as PNG atomically; returns the path."""
    from PIL import Image

    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or image.dtype != np.uint8:
        raise InputError(f"save_png: expected an (H, W, 3) uint8 image, got {image.dtype} {image.shape}")
    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    path = Path(path)
    atomic_write_bytes(path, buf.getvalue())
    return path


# ------------------------------------------------------------------------------------------------
# objects
# ------------------------------------------------------------------------------------------------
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
        if part.mesh is not None:
            out.append(colours(len(part.mesh.faces), _shade_variant(KIND_COLORS[part.kind], k), part.fies))
    return out


def _posed_arrays(obj: ArticulatedObject, q: Mapping[str, float] | None, T_world_obj: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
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
    T_w = np.eye(4) if T_world_obj is None else np.asarray(T_world_obj, np.float64)
    meshes = [trimesh.Trimesh(v, f, process=False) for v, f in _posed_arrays(obj, q, T_w)]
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
    T_w = np.eye(4) if T_world_obj is None else np.asarray(T_world_obj, np.float64)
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


def _corners(bounds: np.ndarray) -> np.ndarray:
    """(8, 3) corners of (2, 3) axis-aligned bounds."""
    return np.array([[bounds[i][0], bounds[j][1], bounds[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def state_bounds(obj: ArticulatedObject, states: Sequence[Mapping[str, float]] = ({},)) -> np.ndarray:
    """(2, 3) object-frame bounds enclosing the object at every state (from posed part boxes)."""
    pts = []
    if obj.base_mesh is not None:
        pts.append(_corners(obj.base_mesh.bounds))
    part_corners = {p.name: _corners(p.mesh.bounds) for p in obj.parts if p.mesh is not None}
    for q in states:
        for name, c in part_corners.items():
            T = obj.T_obj_part(name, q)
            pts.append(c @ T[:3, :3].T + T[:3, 3])
    if not pts:
        raise InputError(f"render: object {obj.name!r} has no geometry")
    p = np.concatenate(pts)
    return np.stack([p.min(0), p.max(0)])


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
    posed = [_posed_arrays(obj, q, np.eye(4)) for q in states]
    tiles = []
    for view in views:
        if isinstance(view, str) and view not in VIEW_DIRECTIONS:
            raise InputError(f"render_object_states: unknown view {view!r}, expected one of {list(VIEW_DIRECTIONS)}")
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


# ------------------------------------------------------------------------------------------------
# scenes
# ------------------------------------------------------------------------------------------------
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
    pts = []
    for obj in scene.objects:
        corners = _corners(state_bounds(obj))
        pts.append(corners @ obj.T_world_obj[:3, :3].T + obj.T_world_obj[:3, 3])
    if not pts:
        raise InputError(f"render_scene: scene {scene.name!r} has no room and no objects")
    p = np.concatenate(pts)
    return np.stack([p.min(0), p.max(0)])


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
        obj_arrays += _posed_arrays(obj, q.get(obj.name), obj.T_world_obj)
        obj_colors += object_face_colors(obj)
        if draw_axes:
            for s in joint_axis_segments(obj, q.get(obj.name), obj.T_world_obj):
                segments.append([s.p0, s.p1])
                seg_colors.append(AXIS_COLORS[s.kind])
    for direction in views:
        T_wc = fit_camera(focus, direction, K, width, height, margin=1.0)
        room_m, room_c = _room_meshes_visible(scene, T_wc[:3, 3])
        arrays = obj_arrays + [(m.vertices, m.faces) for m in room_m]
        colors = obj_colors + [_face_colors(m, c) for m, c in zip(room_m, room_c)]
        img = shade(raycast_arrays(arrays, K, T_wc, width, height), colors)
        if segments:
            img = draw_segments(img, np.array(segments), K, T_wc, seg_colors)
        tiles.append(label_image(img, scene.name))
    return tile_images(tiles, cols=len(tiles))


__all__ = [
    "AXIS_COLORS",
    "FIE_COLORS",
    "KIND_COLORS",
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
