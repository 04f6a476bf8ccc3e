"""A handheld walk-through: a person carries the camera once around the room, looking at objects.

Path (room interior = ``room.origin_m`` + [0, size]; heights above its floor): a closed loop around the room centre (an ellipse at ``loop_fraction`` of the free half-
extents, perturbed by random low-frequency harmonics), pushed radially out of the clearance zones
around walls and object footprints, smoothed, and sampled at equal arc length. Without a room the
loop orbits the objects at about ``preferred_distance_m``.

Camera height: ``height_min_m``..``height_max_m`` (a slow random oscillation, like a walking
person's hand). Gaze: every frame looks at one object (scores favour objects at about
``preferred_distance_m``, seen from their front (-Y of the object frame), ahead of the walking
direction rather than behind); every object gets at least ``min_frames_per_object`` frames when
the frame budget allows, then the look direction is smoothed over time (a pan between objects)
and a small smooth rotation jitter is added. The camera is OpenCV-style (x right, y down,
z forward) with the image horizon level before jitter.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from funart.config_checks import require_finite_non_negative
from funart.errors import ConfigError, InputError
from funart.geometry import rotation_about_axis
from funart.scene import SceneGraph

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrajectoryConfig:
    """Shape of the walk-through (see the module docstring). Units in names."""

    height_min_m: float = 1.3
    height_max_m: float = 1.7
    wall_clearance_m: float = 0.45
    object_clearance_m: float = 0.35
    loop_fraction: float = 0.5
    preferred_distance_m: float = 1.6
    harmonic_amplitude: float = 0.08
    gaze_smoothing_frames: float = 2.0
    rotation_jitter_deg: float = 1.5
    min_frames_per_object: int = 4

    def __post_init__(self) -> None:
        if not 0 < self.height_min_m <= self.height_max_m:
            raise ConfigError(f"TrajectoryConfig: expected 0 < height_min_m <= height_max_m, got {self.height_min_m}, {self.height_max_m}")
        require_finite_non_negative(self, "wall_clearance_m", "object_clearance_m", "harmonic_amplitude", "gaze_smoothing_frames",
                                    "rotation_jitter_deg")
        if not 0 < self.loop_fraction <= 1:
            raise ConfigError(f"TrajectoryConfig.loop_fraction: expected a value in (0, 1], got {self.loop_fraction!r}")
        if not self.preferred_distance_m > 0:
            raise ConfigError(f"TrajectoryConfig.preferred_distance_m: expected > 0, got {self.preferred_distance_m!r}")
        if self.min_frames_per_object < 0:
            raise ConfigError(f"TrajectoryConfig.min_frames_per_object: expected >= 0, got {self.min_frames_per_object!r}")


def look_at(eye: np.ndarray, forward: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """(4, 4) T_world_cam of an OpenCV camera at ``eye`` looking along ``forward`` (level horizon)."""
    z = np.asarray(forward, dtype=np.float64)
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:  # looking straight up or down: any horizontal x will do
        x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = eye
    return T


def _object_boxes(scene: SceneGraph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World AABBs (K, 2, 3), centres (K, 3) and xy front directions (K, 2) of the objects."""
    boxes, fronts = [], []
    for obj in scene.objects:
        mesh = obj.mesh_at()
        v = mesh.vertices @ obj.T_world_obj[:3, :3].T + obj.T_world_obj[:3, 3]
        boxes.append(np.stack([v.min(0), v.max(0)]))
        f = obj.T_world_obj[:3, :3] @ np.array([0.0, -1.0, 0.0])
        n = np.linalg.norm(f[:2])
        fronts.append(f[:2] / n if n > 1e-6 else np.zeros(2))
    if not boxes:
        return np.zeros((0, 2, 3)), np.zeros((0, 3)), np.zeros((0, 2))
    boxes_a = np.stack(boxes)
    return boxes_a, boxes_a.mean(axis=1), np.stack(fronts)


def _clearance(xy: np.ndarray, boxes: np.ndarray, room_lo: np.ndarray | None, room_hi: np.ndarray | None) -> np.ndarray:
    """(M,) distance (m) from xy points to the nearest object footprint (negative inside one).

    Points outside the free room rectangle [room_lo, room_hi] get -inf.
    """
    out = np.full(len(xy), np.inf)
    for b in boxes:
        lo, hi = b[0, :2], b[1, :2]
        outside = np.maximum(np.maximum(lo - xy, xy - hi), 0.0)
        dist = np.linalg.norm(outside, axis=1)
        inside = -np.min(np.minimum(xy - lo, hi - xy), axis=1)
        out = np.minimum(out, np.where(dist > 0, dist, inside))
    if room_lo is not None:
        out[np.any(xy < room_lo - 1e-9, axis=1) | np.any(xy > room_hi + 1e-9, axis=1)] = -np.inf
    return out


def _loop(scene: SceneGraph, cfg: TrajectoryConfig, boxes: np.ndarray, rng: np.random.Generator, samples: int = 720) -> np.ndarray:
    """(samples, 2) closed loop in the xy plane, collision-free where the room allows."""
    theta = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    harm = np.ones(samples)
    for k in (2, 3):
        harm += rng.uniform(0.0, cfg.harmonic_amplitude) * np.cos(k * theta + rng.uniform(0, 2 * np.pi))
    if scene.room is not None:
        room = scene.room
        origin = np.asarray(getattr(room, "origin_m", (0.0, 0.0, 0.0)), dtype=np.float64)[:2]
        centre = origin + np.array([room.size_x_m / 2, room.size_y_m / 2])
        lo = origin + cfg.wall_clearance_m
        hi = origin + np.array([room.size_x_m, room.size_y_m]) - cfg.wall_clearance_m
        if np.any(hi <= lo):
            raise InputError(f"scene {scene.name!r}: room {room.size_x_m} x {room.size_y_m} m is too small for a walk-through")
        half = (hi - lo) / 2
        fractions = np.linspace(0.1, 1.0, 46)
        f0 = cfg.loop_fraction
    else:
        if not len(boxes):
            raise InputError(f"scene {scene.name!r}: no room and no objects to walk around")
        centre = boxes[:, :, :2].mean(axis=(0, 1))
        half = (boxes[:, 1, :2].max(0) - boxes[:, 0, :2].min(0)) / 2 + cfg.preferred_distance_m
        lo = hi = None
        fractions = np.linspace(0.3, 2.0, 69)
        f0 = 1.0
    dirs = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    # for every direction the radial fraction nearest to the preferred one that keeps the
    # clearance; where none does, the one farthest from any object
    cand = centre + dirs[:, None, :] * half * fractions[None, :, None] * harm[:, None, None]  # [S, F, 2]
    clear = _clearance(cand.reshape(-1, 2), boxes, lo, hi).reshape(samples, len(fractions))
    ok = clear >= cfg.object_clearance_m
    cost = np.where(ok, np.abs(fractions - f0)[None, :], np.inf)
    chosen = fractions[np.argmin(cost, axis=1)]
    none_ok = ~ok.any(axis=1)
    if none_ok.any():
        log.info("scene %s: %d of %d loop directions pass closer than %.2f m to an object", scene.name, int(none_ok.sum()), samples, cfg.object_clearance_m)
        chosen[none_ok] = fractions[np.argmax(clear[none_ok], axis=1)]
    # smooth the radial profile (a walking person does not zig-zag)
    smooth = gaussian_filter1d(chosen, sigma=samples / 60, mode="wrap")
    pts = centre + dirs * half * smooth[:, None] * harm[:, None]
    raw = centre + dirs * half * chosen[:, None] * harm[:, None]
    bad = _clearance(pts, boxes, lo, hi) < np.minimum(_clearance(raw, boxes, lo, hi), cfg.object_clearance_m)
    pts[bad] = raw[bad]  # smoothing must not walk into an object
    if lo is not None:
        pts = np.clip(pts, lo, hi)
    return pts


def _resample_closed(pts: np.ndarray, n: int, start: float) -> tuple[np.ndarray, np.ndarray]:
    """n points at equal arc length along the closed polyline, from fraction ``start``; tangents."""
    closed = np.vstack([pts, pts[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    q = ((start + np.arange(n) / n) % 1.0) * total
    x = np.interp(q, s, closed[:, 0])
    y = np.interp(q, s, closed[:, 1])
    out = np.stack([x, y], axis=1)
    tang = np.roll(out, -1, axis=0) - np.roll(out, 1, axis=0)
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-9)
    return out, tang


def _gaze_scores(eye: np.ndarray, tang: np.ndarray, centres: np.ndarray, fronts: np.ndarray, cfg: TrajectoryConfig) -> np.ndarray:
    """(N, K) how attractive object k is to look at from frame i."""
    d = centres[None, :, :] - eye[:, None, :]  # [N, K, 3]
    r = np.linalg.norm(d, axis=-1)
    dxy = d[..., :2] / np.maximum(np.linalg.norm(d[..., :2], axis=-1, keepdims=True), 1e-9)
    dist_term = np.exp(-0.5 * ((r - cfg.preferred_distance_m) / 0.9) ** 2)
    front_cos = np.sum(-dxy * fronts[None], axis=-1)  # camera in front of the object: > 0
    front_term = 0.35 + 0.65 * np.clip(front_cos, 0.0, 1.0)
    head_cos = np.sum(dxy * tang[:, None, :], axis=-1)
    head_term = 0.15 + 0.85 * (1.0 + head_cos) / 2.0
    return dist_term * front_term * head_term


def _assign_targets(scores: np.ndarray, min_frames: int) -> np.ndarray:
    """(N,) object index per frame: the best (temporally smoothed) score, then coverage."""
    n, k = scores.shape
    smooth = gaussian_filter1d(scores, sigma=2.0, axis=0, mode="wrap")
    target = np.argmax(smooth, axis=1)
    m = min(min_frames, n // max(k, 1))
    if m <= 0:
        return target
    if min_frames * k > n:
        log.warning("%d frames cannot give each of %d objects %d frames; using %d each", n, k, min_frames, m)
    for obj in np.argsort(np.bincount(target, minlength=k), kind="stable"):
        count = int(np.sum(target == obj))
        if count >= m:
            continue
        # the m consecutive (circular) frames where this object scores best
        window = np.convolve(np.concatenate([smooth[:, obj], smooth[: m - 1, obj]]), np.ones(m), mode="valid")
        start = int(np.argmax(window))
        target[(start + np.arange(m)) % n] = obj
    return target


def _smooth_rotation_noise(n: int, std_deg: float, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) rotation vectors (rad): Gaussian noise low-passed over ~2 frames, std ``std_deg``."""
    raw = rng.standard_normal((n, 3))
    if n > 1:
        raw = gaussian_filter1d(raw, sigma=2.0, axis=0, mode="wrap")
        raw /= np.maximum(raw.std(axis=0, keepdims=True), 1e-9)
    return raw * math.radians(std_deg)


def walkthrough_trajectory(scene: SceneGraph, frames: int, config: TrajectoryConfig, rng: np.random.Generator) -> np.ndarray:
    """(frames, 4, 4) float64 T_world_cam of a handheld walk-through (module docstring)."""
    if frames < 1:
        raise ConfigError(f"frames: expected >= 1, got {frames}")
    boxes, centres, fronts = _object_boxes(scene)
    loop = _loop(scene, config, boxes, rng)
    direction = 1 if rng.random() < 0.5 else -1
    loop = loop[::direction]
    xy, tang = _resample_closed(loop, frames, rng.random())
    phase = rng.uniform(0, 2 * np.pi)
    mid = (config.height_min_m + config.height_max_m) / 2
    amp = (config.height_max_m - config.height_min_m) / 2
    s = np.arange(frames) / frames
    height = mid + amp * 0.8 * np.sin(2 * np.pi * 2 * s + phase) + amp * 0.2 * np.sin(2 * np.pi * 7 * s + 2 * phase)
    floor_z = float(getattr(scene.room, "origin_m", (0.0, 0.0, 0.0))[2]) if scene.room is not None else 0.0
    eye = np.column_stack([xy, floor_z + np.clip(height, config.height_min_m, config.height_max_m)])
    if len(centres):
        scores = _gaze_scores(eye, tang, centres, fronts, config)
        target = _assign_targets(scores, config.min_frames_per_object)
        look = centres[target] - eye
    else:
        look = np.column_stack([tang, np.full(frames, -0.3)])
    look /= np.linalg.norm(look, axis=1, keepdims=True)
    if frames > 1 and config.gaze_smoothing_frames > 0:
        look = gaussian_filter1d(look, sigma=config.gaze_smoothing_frames, axis=0, mode="wrap")
        look /= np.maximum(np.linalg.norm(look, axis=1, keepdims=True), 1e-9)
    # keep the pitch within +-70 degrees so the level-horizon construction stays well defined
    horiz = np.linalg.norm(look[:, :2], axis=1)
    max_pitch = math.radians(70)
    too_steep = np.arctan2(np.abs(look[:, 2]), horiz) > max_pitch
    if too_steep.any():
        hdir = look[too_steep, :2] / np.maximum(horiz[too_steep, None], 1e-9)
        hdir[horiz[too_steep] < 1e-9] = tang[too_steep][horiz[too_steep] < 1e-9]
        look[too_steep] = np.column_stack([hdir * math.cos(max_pitch), np.sign(look[too_steep, 2]) * math.sin(max_pitch)])
    jitter = _smooth_rotation_noise(frames, config.rotation_jitter_deg, rng)
    poses = np.empty((frames, 4, 4))
    for i in range(frames):  # per frame, not per pixel: 4x4 algebra only
        T = look_at(eye[i], look[i])
        angle = float(np.linalg.norm(jitter[i]))
        if angle > 0:
            T[:3, :3] = T[:3, :3] @ rotation_about_axis(jitter[i] / angle, angle)
        poses[i] = T
    return poses
