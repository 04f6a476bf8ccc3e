"""Virtual RGB-D capture: handheld walk-through poses, ray-cast views and a depth-sensor noise model.

Heavy dependency: open3d (imported when a renderer is built, not at import time).
"""

from funart.capture.noise import NOISELESS, DepthNoiseConfig, apply_depth_noise, depth_edges, jitter_pose
from funart.capture.render import RenderResult, SceneRenderer, ShadingConfig, object_color
from funart.capture.trajectory import TrajectoryConfig, look_at, walkthrough_trajectory
from funart.capture.virtual import CaptureConfig, capture_sequence, capture_to_disk, true_poses

__all__ = [
    "NOISELESS",
    "CaptureConfig",
    "DepthNoiseConfig",
    "RenderResult",
    "SceneRenderer",
    "ShadingConfig",
    "TrajectoryConfig",
    "apply_depth_noise",
    "capture_sequence",
    "capture_to_disk",
    "depth_edges",
    "jitter_pose",
    "look_at",
    "object_color",
    "true_poses",
    "walkthrough_trajectory",
]
