"""Ray-cast rendering of a SceneGraph: clean depth, instance ids, normals and Lambert-shaded RGB.

Ray casting is ``funart.raycast.Raycaster`` (open3d's Embree scene, CPU). Instance ids: object index in
``scene.objects`` + 1; 0 for the room structure (floor, walls, ceiling) and for pixels that hit
nothing. Every object is rendered at rest (all joints q = 0), placed by ``T_world_obj``; its base
and each part are separate geometries sharing the object's id, FIE faces (handles, knobs, ...)
drawn in a darker metallic grey.

Colour: albedo per object from a hash of its name (stable under reordering), per part a small
brightness change, modulated by a smooth procedural pattern of the world position (texture-free
variation), shaded with ambient + a headlight at the camera + a fixed sun direction, plus
Gaussian sensor noise. Pixels without a hit are black.
"""

from __future__ import annotations

import colorsys
import logging
import zlib
from dataclasses import dataclass

import numpy as np
import trimesh

from funart.config_checks import require_finite_non_negative
from funart.datasets.rgbd import CameraIntrinsics
from funart.errors import ConfigError, InputError
from funart.raycast import Raycaster
from funart.scene import SceneGraph

log = logging.getLogger(__name__)

_ROOM_ALBEDO = {
    "floor": (0.55, 0.42, 0.30),
    "ceiling": (0.92, 0.92, 0.90),
}
_WALL_ALBEDO = (0.85, 0.83, 0.78)
_FIE_ALBEDO = (0.22, 0.22, 0.24)


@dataclass(frozen=True)
class ShadingConfig:
    """Lambert shading of the virtual RGB camera (intensities are fractions of the albedo)."""

    ambient: float = 0.30
    headlight: float = 0.50
    sun: float = 0.30
    sun_direction: tuple[float, float, float] = (0.3, 0.2, 1.0)
    texture_amplitude: float = 0.10
    texture_period_m: float = 0.23
    color_noise_std_8bit: float = 2.0

    def __post_init__(self) -> None:
        require_finite_non_negative(self, "ambient", "headlight", "sun", "texture_amplitude", "texture_period_m", "color_noise_std_8bit")
        if self.texture_period_m <= 0:
            raise ConfigError(f"ShadingConfig.texture_period_m: expected > 0, got {self.texture_period_m!r}")
        if not np.linalg.norm(self.sun_direction) > 0:
            raise ConfigError("ShadingConfig.sun_direction: expected a non-zero vector")


@dataclass(frozen=True, eq=False)
class RenderResult:
    """One rendered view. Arrays are (H, W[, 3]); depth is along the optical axis (m), 0 = no hit."""

    depth_m: np.ndarray  # (H, W) float32
    instance: np.ndarray  # (H, W) uint16, object index + 1, 0 = room / nothing
    normals_world: np.ndarray  # (H, W, 3) float32 unit face normals (0 where no hit)
    cos_incidence: np.ndarray  # (H, W) float32 |cos| of the angle between ray and normal
    albedo: np.ndarray  # (H, W, 3) float32 in [0, 1]
    hit_world: np.ndarray  # (H, W, 3) float32 world points (0 where no hit)


def object_color(name: str) -> np.ndarray:
    """(3,) float albedo of an object, stable for its name: a saturated, mid-bright hue."""
    h = zlib.crc32(name.encode("utf-8"))
    hue = (h % 360) / 360.0
    sat = 0.45 + 0.25 * ((h >> 9) % 100) / 100.0
    val = 0.55 + 0.3 * ((h >> 17) % 100) / 100.0
    return np.array(colorsys.hsv_to_rgb(hue, sat, val))


def _fie_faces(faces_count: int, fies) -> np.ndarray:
    mask = np.zeros(faces_count, dtype=bool)
    for fie in fies:
        if fie.face_indices is not None:
            mask[np.asarray(fie.face_indices, dtype=np.int64)] = True
    return mask


class SceneRenderer:
    """Holds the ray-casting scene of one SceneGraph; ``render`` draws a view from a camera pose."""

    def __init__(self, scene: SceneGraph, shading: ShadingConfig | None = None):
        self.scene = scene
        self.shading = shading or ShadingConfig()
        arrays: list[tuple[np.ndarray, np.ndarray]] = []
        geom_instance: list[int] = []
        face_albedo: list[np.ndarray] = []
        offsets: list[int] = []
        self._phase: list[np.ndarray] = []
        n_faces = 0

        def add(mesh: trimesh.Trimesh, instance: int, albedo: np.ndarray, phase: np.ndarray) -> None:
            nonlocal n_faces
            arrays.append((mesh.vertices, mesh.faces))
            geom_instance.append(instance)
            offsets.append(n_faces)
            face_albedo.append(albedo)
            self._phase.append(phase)
            n_faces += len(mesh.faces)

        if scene.room is not None:
            for name, mesh in scene.room.static_meshes().items():
                alb = np.array(_ROOM_ALBEDO.get(name, _WALL_ALBEDO))
                add(mesh, 0, np.tile(alb, (len(mesh.faces), 1)), np.zeros(3))
        for k, obj in enumerate(scene.objects):
            base_colour = object_color(obj.name)
            phase = (np.array([zlib.crc32(f"{obj.name}/{a}".encode()) % 628 for a in "xyz"]) / 100.0)
            pieces: list[tuple[trimesh.Trimesh, np.ndarray, list]] = []
            if obj.base_mesh is not None:
                pieces.append((obj.base_mesh, obj.T_world_obj, obj.base_fies))
            for part in obj.parts:
                if part.mesh is not None:
                    pieces.append((part.mesh, obj.T_world_obj @ obj.T_obj_part(part.name), part.fies))
            if not pieces:
                raise InputError(f"scene {scene.name!r}: object {obj.name!r} has no geometry to render")
            for j, (mesh, T, fies) in enumerate(pieces):
                world = mesh.copy()
                world.apply_transform(T)
                colour = np.clip(base_colour * (1.0 - 0.12 * (j % 3) + 0.06 * (j > 0)), 0.0, 1.0)
                alb = np.tile(colour, (len(world.faces), 1))
                alb[_fie_faces(len(world.faces), fies)] = _FIE_ALBEDO
                add(world, k + 1, alb, phase)
        self._geom_instance = np.asarray(geom_instance, dtype=np.uint16)
        self._face_albedo = np.concatenate(face_albedo).astype(np.float32) if face_albedo else np.zeros((0, 3), np.float32)
        self._offsets = np.asarray(offsets, dtype=np.int64)
        self._phases = np.stack(self._phase) if self._phase else np.zeros((0, 3))
        if not geom_instance:
            raise InputError(f"scene {scene.name!r}: nothing to render (no room and no objects)")
        self._caster = Raycaster(arrays)

    @property
    def instance_names(self) -> dict[int, str]:
        """Instance id -> object name (ids are object index + 1)."""
        return {k + 1: obj.name for k, obj in enumerate(self.scene.objects)}

    def _rays(self, intrinsics: CameraIntrinsics) -> np.ndarray:
        """(H * W, 3) float32 camera rays with z = 1, cached per intrinsics."""
        if getattr(self, "_rays_key", None) != intrinsics:
            self._rays_cam = intrinsics.pixel_rays().reshape(-1, 3).astype(np.float32)
            self._rays_key = intrinsics
        return self._rays_cam

    def cast(self, T_world_cam: np.ndarray, intrinsics: CameraIntrinsics) -> RenderResult:
        """Ray-cast one view (no shading): depth, ids, normals, albedo."""
        H, W = intrinsics.shape
        T = np.asarray(T_world_cam, dtype=np.float64)
        R = T[:3, :3].astype(np.float32)
        origin = T[:3, 3].astype(np.float32)
        rc = self._rays(intrinsics)
        dirs = rc[:, 0:1] * R[:, 0] + rc[:, 1:2] * R[:, 1] + rc[:, 2:3] * R[:, 2]  # R @ ray, [N, 3]
        rays = np.empty((len(rc), 6), dtype=np.float32)
        rays[:, :3] = origin
        rays[:, 3:] = dirs
        hits = self._caster.cast(rays)  # t: the parameter along the z = 1 ray, i.e. the depth
        idx = np.flatnonzero(hits.hit)
        g = hits.mesh[idx]
        prim = hits.face[idx]
        nrm = hits.normal[idx]
        th = hits.t[idx]
        d = dirs[idx]
        n_pix = H * W
        depth = np.zeros(n_pix, dtype=np.float32)
        depth[idx] = th
        instance = np.zeros(n_pix, dtype=np.uint16)
        instance[idx] = self._geom_instance[g]
        cos_inc = np.zeros(n_pix, dtype=np.float32)
        cos_inc[idx] = np.abs(np.sum(nrm * d, axis=1)) / np.linalg.norm(d, axis=1)
        pts = origin + d * th[:, None]
        alb = self._face_albedo[self._offsets[g] + prim]
        # texture-free variation: a smooth pattern of the world position, phase per object
        s = self.shading
        if s.texture_amplitude > 0:
            ph = self._phases[g].astype(np.float32)
            w = np.float32(2 * np.pi / s.texture_period_m)
            pattern = (np.sin(w * pts[:, 0] + ph[:, 0]) * np.sin(w * 0.83 * pts[:, 1] + ph[:, 1]) + np.sin(w * 1.37 * pts[:, 2] + ph[:, 2])) / 2
            alb = alb * (1.0 + np.float32(s.texture_amplitude) * pattern[:, None])
        albedo = np.zeros((n_pix, 3), dtype=np.float32)
        albedo[idx] = np.clip(alb, 0.0, 1.0)
        normals = np.zeros((n_pix, 3), dtype=np.float32)
        normals[idx] = nrm
        hit_world = np.zeros((n_pix, 3), dtype=np.float32)
        hit_world[idx] = pts
        return RenderResult(
            depth_m=depth.reshape(H, W),
            instance=instance.reshape(H, W),
            normals_world=normals.reshape(H, W, 3),
            cos_incidence=cos_inc.reshape(H, W),
            albedo=albedo.reshape(H, W, 3),
            hit_world=hit_world.reshape(H, W, 3),
        )

    def shade(self, result: RenderResult, T_world_cam: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """(H, W, 3) uint8 RGB of a cast view: ambient + headlight + sun Lambert, optional noise."""
        s = self.shading
        H, W = result.depth_m.shape
        idx = np.flatnonzero(result.depth_m.reshape(-1) > 0)
        n = result.normals_world.reshape(-1, 3)[idx]
        sun = np.asarray(s.sun_direction, dtype=np.float32)
        sun = sun / np.linalg.norm(sun)
        to_cam = np.asarray(T_world_cam, dtype=np.float32)[:3, 3] - result.hit_world.reshape(-1, 3)[idx]
        to_cam /= np.maximum(np.linalg.norm(to_cam, axis=1, keepdims=True), 1e-9)
        # normals of closed boxes face outward; a face seen from behind is lit like its front
        facing = np.sum(n * to_cam, axis=1)
        n = np.where(facing[:, None] < 0, -n, n)
        light = s.ambient + s.headlight * np.clip(np.abs(facing), 0, 1) + s.sun * np.clip(n @ sun, 0, 1)
        rgb = np.zeros((H * W, 3), dtype=np.float32)
        rgb[idx] = result.albedo.reshape(-1, 3)[idx] * (light[:, None] * 255.0)
        if rng is not None and s.color_noise_std_8bit > 0:
            rgb[idx] += rng.standard_normal((len(idx), 3), dtype=np.float32) * np.float32(s.color_noise_std_8bit)
        return np.clip(np.rint(rgb), 0, 255).astype(np.uint8).reshape(H, W, 3)

    def closest_surface(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) float64 distance (m) from world points to the nearest scene surface, (N,) uint16 its instance id."""
        closest, mesh = self._caster.closest_points(points_world)
        dist = np.linalg.norm(closest - np.asarray(points_world, dtype=np.float64).reshape(-1, 3), axis=1)
        return dist, self._geom_instance[np.clip(mesh, 0, len(self._geom_instance) - 1)]
