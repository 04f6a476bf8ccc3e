"""Virtual scans for the native SC-VAE's data: objects in rooms, captured, fused, converted.

The TSDF route is what ``funart run`` gives the backbone on a real scan (holes where the camera
never looked, noise, a fused surface half a cell off the mesh), so the SC-VAE must see it in
training. A scan here is: a scene (one object against a wall of a small room, like the pm-room
scenes of :mod:`funart.eval.splits` but at a random yaw, wall and lateral offset; or a composed
procedural scene), a virtual capture (:mod:`funart.capture`) with a random viewing distance and
depth-noise level, an instance TSDF fused from it with the capture's instance masks
(:mod:`funart.mapping`), and one O-Voxel per ground-truth object through the direct TSDF route
(:func:`funart.ovoxel.tsdf_to_ovoxel`), at every requested resolution.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from funart.errors import ConfigError, InputError


@dataclass(frozen=True)
class ScanConfig:
    """Capture and fusion of one virtual scan; ranges are sampled per scan (uniformly).

    distance_m: the trajectory's preferred viewing distance. noise_scale: multiplies the depth
    noise model's base and quadratic sigmas. yaw_jitter_deg: the object's angle to its wall.
    lateral: the object's offset along its wall, as a fraction of the free wall length (0 = centred).
    """

    frames: int = 30
    width: int = 320
    height: int = 240
    voxel_size_m: float = 0.01
    min_frames_seen: int = 3
    distance_m: tuple[float, float] = (1.1, 2.2)
    noise_scale: tuple[float, float] = (0.5, 2.0)
    yaw_jitter_deg: float = 20.0
    lateral: float = 0.4
    margin_m: float = 1.2

    def __post_init__(self) -> None:
        if self.frames < 1 or self.width < 8 or self.height < 8:
            raise ConfigError(f"ScanConfig: frames >= 1 and an image of at least 8 x 8 expected, got {self}")
        for name in ("distance_m", "noise_scale"):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi):
                raise ConfigError(f"ScanConfig.{name}: expected 0 < low <= high, got {lo}, {hi}")
        if not 0 <= self.lateral < 1:
            raise ConfigError(f"ScanConfig.lateral: expected [0, 1), got {self.lateral}")

    @classmethod
    def from_dict(cls, d: dict) -> "ScanConfig":
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def object_room_scene(obj, name: str, rng: np.random.Generator, cfg: ScanConfig):
    """A small room with ``obj`` (at rest) backed against a random wall, at a random yaw.

    The object's back (+y of its frame, as in ``pm_room_scene``) faces the wall; ``obj`` is
    modified in place (``T_world_obj``) and returned inside the SceneGraph.
    """
    from funart.geometry import make_transform, rotation_about_axis
    from funart.scene import Room, SceneGraph

    lo, hi = obj.bounds()
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    wall = int(rng.integers(4))  # 0: +y (north), 1: -x, 2: -y, 3: +x: the back faces that wall
    yaw = wall * math.pi / 2 + math.radians(float(rng.uniform(-cfg.yaw_jitter_deg, cfg.yaw_jitter_deg)))
    R = rotation_about_axis(np.array([0.0, 0.0, 1.0]), yaw)
    rc = corners @ R.T
    rlo, rhi = rc.min(0), rc.max(0)
    ext = rhi - rlo
    side = float(max(2.5, max(ext[0], ext[1]) + 2 * cfg.margin_m + 0.6))
    size = math.ceil(side * 10) / 10
    room = Room(size, size, float(max(2.6, math.ceil((ext[2] + 0.6) * 10) / 10)))
    gap = 0.02
    along = 0 if wall in (0, 2) else 1  # the axis along the wall
    free = size - ext[along] - 2 * 0.3
    centre = np.array([size / 2, size / 2])
    centre[along] += float(rng.uniform(-cfg.lateral, cfg.lateral)) * max(free, 0.0) / 2
    t = np.zeros(3)
    t[along] = centre[along] - (rlo[along] + rhi[along]) / 2
    across = 1 - along
    if wall in (0, 3):  # against the max wall of the across axis
        t[across] = size - gap - rhi[across]
    else:
        t[across] = gap - rlo[across]
    t[2] = -rlo[2]
    obj.T_world_obj = make_transform(R, t)
    return SceneGraph(name, [obj], room=room, source={"backbone_scan": name, "object": obj.name, "wall": wall,
                                                     "yaw_rad": yaw})


def capture_config(rng: np.random.Generator, cfg: ScanConfig, seed: int):
    from funart.capture import CaptureConfig, DepthNoiseConfig, TrajectoryConfig

    k = float(rng.uniform(*cfg.noise_scale))
    base = DepthNoiseConfig()
    noise = dataclasses.replace(base, sigma_base_m=base.sigma_base_m * k, sigma_quad_per_m=base.sigma_quad_per_m * k)
    traj = TrajectoryConfig(preferred_distance_m=float(rng.uniform(*cfg.distance_m)))
    return CaptureConfig(frames=cfg.frames, width=cfg.width, height=cfg.height, seed=seed, noise=noise, trajectory=traj), k


def scan_objects(scene, capture, resolutions: tuple[int, ...], cfg: ScanConfig) -> dict[str, dict]:
    """Capture ``scene``, fuse it and convert every GT object the map found.

    Returns {gt object name: {"ovoxels": {R: OVoxel}, "T_world_obj": (4, 4), "frames_seen": int,
    "points": int}}; the largest map instance of a GT object wins. Objects the map missed are absent.
    """
    from funart.capture import capture_sequence
    from funart.mapping import TSDFConfig, build_map, extract_objects
    from funart.ovoxel import TSDFToOVoxelConfig, tsdf_to_ovoxel

    seq = capture_sequence(scene, capture)
    tsdf, _stats = build_map(seq, None, TSDFConfig(voxel_size_m=cfg.voxel_size_m))
    by_name = {o.name: o for o in scene.objects}
    best: dict[str, object] = {}
    for inst in extract_objects(tsdf, min_frames_seen=cfg.min_frames_seen):
        if inst.gt_name in by_name and (inst.gt_name not in best or len(inst.points_world) > len(best[inst.gt_name].points_world)):
            best[inst.gt_name] = inst
    out: dict[str, dict] = {}
    for name, inst in best.items():
        ovs = {}
        for R in resolutions:
            ovs[R] = tsdf_to_ovoxel(tsdf, inst.points_world, None, TSDFToOVoxelConfig(resolution=R))
        if min(len(o.coords) for o in ovs.values()) == 0:
            continue
        out[name] = {"ovoxels": ovs, "T_world_obj": np.asarray(by_name[name].T_world_obj).tolist(),
                     "frames_seen": int(inst.frames_seen), "points": int(len(inst.points_world))}
    return out


def scan_single_object(obj, name: str, seed_key: list[int], resolutions: tuple[int, ...], cfg: ScanConfig) -> dict:
    """One object in its own room (see :func:`object_room_scene`), scanned; returns the
    :func:`scan_objects` record of that object plus the sampled scan parameters."""
    rng = np.random.default_rng(seed_key)
    scene = object_room_scene(obj, name, rng, cfg)
    capture, k = capture_config(rng, cfg, seed=int(rng.integers(0, 2**31 - 1)))
    found = scan_objects(scene, capture, resolutions, cfg)
    if obj.name not in found:
        raise InputError(f"scan {name}: the map has no instance of {obj.name} seen in >= {cfg.min_frames_seen} frames")
    rec = found[obj.name]
    rec["scan"] = {"wall": scene.source["wall"], "yaw_rad": scene.source["yaw_rad"], "noise_scale": k,
                   "distance_m": capture.trajectory.preferred_distance_m, "room_m": scene.room.size_x_m}
    return rec


def scan_procedural_scene(seed: int, n_objects: int, seed_key: list[int], resolutions: tuple[int, ...], cfg: ScanConfig) -> dict[str, dict]:
    """A composed procedural scene (``generate_scene(seed, n_objects)``), scanned; returns the
    :func:`scan_objects` records keyed by object index in the scene (``o0``, ``o1``, ...)."""
    from funart.procgen import generate_scene

    rng = np.random.default_rng(seed_key)
    scene = generate_scene(int(seed), n_objects=n_objects)
    capture, k = capture_config(rng, cfg, seed=int(rng.integers(0, 2**31 - 1)))
    found = scan_objects(scene, capture, resolutions, cfg)
    out = {}
    for i, obj in enumerate(scene.objects):
        if obj.name in found:
            rec = found[obj.name]
            rec["scan"] = {"noise_scale": k, "distance_m": capture.trajectory.preferred_distance_m, "object": obj.name,
                           "category": obj.category}
            out[f"o{i}"] = rec
    return out
