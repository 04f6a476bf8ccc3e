"""A depth-sensor noise model for virtual captures: what a structured-light / ToF camera gets wrong.

Applied to a clean rendered depth image (z along the optical axis, metres), in this order:

1. range limits: no return nearer than ``min_range_m`` or farther than ``max_range_m``;
2. grazing incidence: the probability of a missing return rises linearly from 0 at
   ``grazing_start_deg`` to 1 at ``grazing_full_deg`` (angle between the ray and the normal);
3. depth discontinuities: a pixel whose depth differs from a 4-neighbour by more than
   ``edge_jump_rel`` x z is an edge (mixed / flying pixel) and is dropped with probability
   ``edge_dropout_prob``;
4. random dropout of ``random_dropout_prob`` of the pixels;
5. axial Gaussian noise with sigma(z) = ``sigma_base_m`` + ``sigma_quad_per_m`` z^2 (the
   Kinect-style quadratic law; 1.2 mm + 1.9 mm/m^2: 3.1 mm at 1 m, 8.8 mm at 2 m).

Pose jitter (the pose written to disk differs from the rendering pose, like a tracker's error):
T_written = T_true @ [R(omega), t] with omega ~ N(0, ``pose_jitter_rot_deg``) per axis (camera
frame) and t ~ N(0, ``pose_jitter_trans_m``) per axis, independent per frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from funart.config_checks import require_finite_non_negative
from funart.errors import ConfigError, shown
from funart.geometry import rotation_about_axis


@dataclass(frozen=True)
class DepthNoiseConfig:
    """Depth and pose noise of a virtual capture (see the module docstring). Units in names."""

    sigma_base_m: float = 0.0012
    sigma_quad_per_m: float = 0.0019
    min_range_m: float = 0.2
    max_range_m: float = 6.0
    grazing_start_deg: float = 72.0
    grazing_full_deg: float = 80.0
    edge_jump_rel: float = 0.04
    edge_dropout_prob: float = 0.7
    random_dropout_prob: float = 0.005
    pose_jitter_rot_deg: float = 0.05
    pose_jitter_trans_m: float = 0.001

    def __post_init__(self) -> None:
        require_finite_non_negative(self, "sigma_base_m", "sigma_quad_per_m", "min_range_m", "edge_jump_rel", "pose_jitter_rot_deg",
                                    "pose_jitter_trans_m")
        if not self.max_range_m > self.min_range_m:
            raise ConfigError(f"DepthNoiseConfig.max_range_m: expected > min_range_m ({self.min_range_m}), got {self.max_range_m!r}")
        if not 0 <= self.grazing_start_deg <= self.grazing_full_deg <= 90:
            raise ConfigError(
                f"DepthNoiseConfig: expected 0 <= grazing_start_deg <= grazing_full_deg <= 90, got {self.grazing_start_deg}, {self.grazing_full_deg}"
            )
        for name in ("edge_dropout_prob", "random_dropout_prob"):
            v = getattr(self, name)
            if not 0 <= v <= 1:
                raise ConfigError(f"DepthNoiseConfig.{name}: expected a probability in [0, 1], got {shown(v)}")

    def sigma_m(self, z_m: np.ndarray | float) -> np.ndarray:
        """Axial noise standard deviation (m) at depth ``z_m`` (m)."""
        z = np.asarray(z_m, dtype=np.float64)
        return self.sigma_base_m + self.sigma_quad_per_m * z * z


NOISELESS = DepthNoiseConfig(
    sigma_base_m=0.0,
    sigma_quad_per_m=0.0,
    grazing_start_deg=90.0,
    grazing_full_deg=90.0,
    edge_dropout_prob=0.0,
    random_dropout_prob=0.0,
    pose_jitter_rot_deg=0.0,
    pose_jitter_trans_m=0.0,
)
"""Only the range limits: the clean rendering (a noise-free capture)."""


def depth_edges(depth_m: np.ndarray, jump_rel: float) -> np.ndarray:
    """(H, W) bool: valid pixels on either side of a depth jump larger than ``jump_rel`` x z.

    Both sides are marked (ToF flying pixels and structured-light shadows hit both); a valid
    pixel next to a pixel without a return (depth 0) counts as an edge as well.
    """
    d = np.asarray(depth_m, dtype=np.float64)
    edge = np.zeros(d.shape, dtype=bool)
    # vertical pairs (rows i, i+1) and horizontal pairs (columns j, j+1)
    jump_v = np.abs(d[1:, :] - d[:-1, :]) > jump_rel * np.maximum(d[1:, :], d[:-1, :])
    jump_h = np.abs(d[:, 1:] - d[:, :-1]) > jump_rel * np.maximum(d[:, 1:], d[:, :-1])
    edge[1:, :] |= jump_v
    edge[:-1, :] |= jump_v
    edge[:, 1:] |= jump_h
    edge[:, :-1] |= jump_h
    return edge & (d > 0)


def apply_depth_noise(
    depth_m: np.ndarray,
    cos_incidence: np.ndarray,
    config: DepthNoiseConfig,
    rng: np.random.Generator,
) -> np.ndarray:
    """Noisy (H, W) float32 depth (m, 0 = no return) from a clean one and |cos| of the incidence angle.

    depth_m: (H, W) float, clean depth along the optical axis, 0 or inf where nothing was hit.
    cos_incidence: (H, W) float in [0, 1], |dot(ray direction, surface normal)|.
    """
    d = np.asarray(depth_m, dtype=np.float64).copy()
    d[~np.isfinite(d)] = 0.0
    keep = (d >= config.min_range_m) & (d <= config.max_range_m)
    d[~keep] = 0.0
    # grazing angles
    if config.grazing_start_deg < 90.0:
        theta = np.degrees(np.arccos(np.clip(np.asarray(cos_incidence, dtype=np.float64), 0.0, 1.0)))
        span = max(config.grazing_full_deg - config.grazing_start_deg, 1e-9)
        p_drop = np.clip((theta - config.grazing_start_deg) / span, 0.0, 1.0)
        keep &= rng.random(d.shape) >= p_drop
    else:
        rng.random(d.shape)  # keep the random stream independent of the configuration
    edges = depth_edges(d, config.edge_jump_rel)
    keep &= ~(edges & (rng.random(d.shape) < config.edge_dropout_prob))
    keep &= rng.random(d.shape) >= config.random_dropout_prob
    noise = rng.standard_normal(d.shape) * config.sigma_m(d)
    out = np.where(keep & (d > 0), d + noise, 0.0)
    out[out < config.min_range_m] = 0.0
    return out.astype(np.float32)


def jitter_pose(T_world_cam: np.ndarray, config: DepthNoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """(4, 4) T_world_cam perturbed in the camera frame (see the module docstring)."""
    omega = rng.standard_normal(3) * math.radians(config.pose_jitter_rot_deg)
    t = rng.standard_normal(3) * config.pose_jitter_trans_m
    angle = float(np.linalg.norm(omega))
    d = np.eye(4)
    if angle > 0:
        d[:3, :3] = rotation_about_axis(omega / angle, angle)
    d[:3, 3] = t
    return np.asarray(T_world_cam, dtype=np.float64) @ d
