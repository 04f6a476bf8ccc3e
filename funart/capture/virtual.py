"""Virtual RGB-D capture of a SceneGraph: walk-through poses, ray-cast views, sensor noise.

``capture_sequence(scene, config)`` returns a lazy ``RGBDSequence``: frame i is rendered when it
is read, from its own random streams (seed, i, purpose), so any frame can be re-rendered alone
and the same seed gives the same bytes. Each frame carries the noisy depth, the written (jittered)
pose and the ground-truth instance mask of the clean rendering (object index + 1, 0 = room /
nothing; ``sequence.instance_names`` maps ids to object names). ``capture_to_disk`` writes it
with ``write_sequence`` (depth as millimetre uint16 PNG).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from funart.capture.noise import DepthNoiseConfig, apply_depth_noise, jitter_pose
from funart.capture.render import SceneRenderer, ShadingConfig
from funart.capture.trajectory import TrajectoryConfig, walkthrough_trajectory
from funart.config_checks import require_integers
from funart.datasets.rgbd import CameraIntrinsics, RGBDFrame, RGBDSequence, write_sequence
from funart.errors import ConfigError
from funart.scene import SceneGraph

log = logging.getLogger(__name__)

# purposes of the per-frame random streams
_POSE, _DEPTH, _COLOR = 0, 1, 2


@dataclass(frozen=True)
class CaptureConfig:
    """A virtual capture. ``noise=None`` renders clean depth with exact poses."""

    frames: int = 90
    width: int = 640
    height: int = 480
    horizontal_fov_deg: float = 62.0
    frame_rate_hz: float = 10.0
    seed: int = 0
    noise: DepthNoiseConfig | None = field(default_factory=DepthNoiseConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    shading: ShadingConfig = field(default_factory=ShadingConfig)

    def __post_init__(self) -> None:
        require_integers(self, 1, "frames", "width", "height")
        if not 1.0 < self.horizontal_fov_deg < 179.0:
            raise ConfigError(f"CaptureConfig.horizontal_fov_deg: expected (1, 179), got {self.horizontal_fov_deg!r}")
        if not (math.isfinite(self.frame_rate_hz) and self.frame_rate_hz > 0):
            raise ConfigError(f"CaptureConfig.frame_rate_hz: expected > 0, got {self.frame_rate_hz!r}")
        require_integers(self, 0, "seed")

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics.from_fov(self.width, self.height, self.horizontal_fov_deg)


def _rng(seed: int, frame: int, purpose: int) -> np.random.Generator:
    return np.random.default_rng([seed, frame, purpose])


def capture_sequence(scene: SceneGraph, config: CaptureConfig | None = None) -> RGBDSequence:
    """A lazy virtual RGB-D sequence of ``scene`` (see the module docstring)."""
    cfg = config or CaptureConfig()
    intr = cfg.intrinsics
    true_poses = walkthrough_trajectory(scene, cfg.frames, cfg.trajectory, np.random.default_rng([cfg.seed, 1 << 20]))
    if cfg.noise is not None:
        written = np.stack([jitter_pose(T, cfg.noise, _rng(cfg.seed, i, _POSE)) for i, T in enumerate(true_poses)])
    else:
        written = true_poses.copy()
    names = tuple(f"{i:06d}" for i in range(cfg.frames))
    renderer: list[SceneRenderer] = []  # built on first use

    def load(i: int) -> RGBDFrame:
        if not renderer:
            renderer.append(SceneRenderer(scene, cfg.shading))
        r = renderer[0]
        view = r.cast(true_poses[i], intr)
        depth = view.depth_m
        if cfg.noise is not None:
            depth = apply_depth_noise(depth, view.cos_incidence, cfg.noise, _rng(cfg.seed, i, _DEPTH))
        color = r.shade(view, true_poses[i], _rng(cfg.seed, i, _COLOR))
        return RGBDFrame(
            index=i,
            name=names[i],
            color=color,
            depth_m=depth,
            T_world_cam=written[i],
            instance=view.instance,
            timestamp_s=i / cfg.frame_rate_hz,
        )

    source = {
        "kind": "virtual_capture",
        "scene": scene.name,
        "config": _jsonable(dataclasses.asdict(cfg)),
        "instance_id_rule": "object index + 1; 0 = room structure or nothing",
    }
    return RGBDSequence(
        intrinsics=intr,
        frame_names=names,
        poses=written,
        load_frame=load,
        has_instance=True,
        instance_names={k + 1: obj.name for k, obj in enumerate(scene.objects)},
        timestamps_s=tuple(i / cfg.frame_rate_hz for i in range(cfg.frames)),
        source=source,
    )


def true_poses(scene: SceneGraph, config: CaptureConfig) -> np.ndarray:
    """(N, 4, 4) the rendering (noise-free) poses of ``capture_sequence(scene, config)``."""
    return walkthrough_trajectory(scene, config.frames, config.trajectory, np.random.default_rng([config.seed, 1 << 20]))


def capture_to_disk(scene: SceneGraph, out: str | Path, config: CaptureConfig | None = None, progress: bool = False) -> Path:
    """Capture ``scene`` and write the sequence folder ``out`` atomically; returns ``out``.
    progress: a bar with one step per rendered frame (on a terminal only, ``funart.progress``)."""
    from funart.progress import sequence_progress

    with sequence_progress(capture_sequence(scene, config), "capture", enabled=progress) as frames:
        return write_sequence(frames, out)


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
