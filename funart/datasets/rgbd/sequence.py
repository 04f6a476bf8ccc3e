"""The in-memory types every RGB-D layout reader produces: intrinsics, a posed frame, a lazy sequence.

Camera model: pinhole, OpenCV convention (x right, y down, z forward), pixel centres at integer
(u, v), no distortion; a camera point (x, y, z) projects to u = fx x / z + cx, v = fy y / z + cy.
Depth is z (along the optical axis), not the ray length. Poses are camera-to-world
``T_world_cam`` in a right-handed, Z-up world, metres (the layout readers convert to this).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from funart.errors import InputError, shown


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention, pixel centres at integer coordinates)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise InputError(f"intrinsics.{name}: expected a positive finite focal length in pixels, got {shown(v)}")
        for name in ("cx", "cy"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"intrinsics.{name}: expected a finite principal point in pixels, got {shown(v)}")
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                raise InputError(f"intrinsics.{name}: expected a positive integer number of pixels, got {shown(v)}")

    @classmethod
    def from_fov(cls, width: int, height: int, horizontal_fov_deg: float) -> "CameraIntrinsics":
        """Square pixels, centred principal point, the given horizontal field of view."""
        if not 1.0 < horizontal_fov_deg < 179.0:
            raise InputError(f"horizontal_fov_deg: expected a value in (1, 179) degrees, got {horizontal_fov_deg!r}")
        f = (width / 2.0) / math.tan(math.radians(horizontal_fov_deg) / 2.0)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, int(width), int(height))

    @classmethod
    def from_matrix(cls, K: np.ndarray, width: int, height: int, where: str) -> "CameraIntrinsics":
        """From a (3, 3) camera matrix (or the top-left of a 4 x 4 one); ``where`` names the source in errors."""
        K = np.asarray(K, dtype=np.float64)
        if K.shape not in ((3, 3), (4, 4)):
            raise InputError(f"{where}: expected a 3 x 3 (or 4 x 4) camera matrix, got shape {K.shape}")
        if not np.all(np.isfinite(K[:3, :3])) or abs(K[0, 1]) > 1e-6 * abs(K[0, 0]) or abs(K[1, 0]) > 1e-9 or K[2, 2] != 1.0:
            raise InputError(f"{where}: expected a pinhole camera matrix [[fx 0 cx] [0 fy cy] [0 0 1]], got {K[:3, :3].tolist()}")
        return cls(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), int(width), int(height))

    def scaled_to(self, width: int, height: int) -> "CameraIntrinsics":
        """The same camera sampled on a width x height pixel grid covering the same image area.

        Pixel centres stay at integer coordinates: u' = (u + 0.5) width / self.width - 0.5.
        """
        sx, sy = width / self.width, height / self.height
        return CameraIntrinsics(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5, int(width), int(height))

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the images."""
        return (self.height, self.width)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def pixel_rays(self) -> np.ndarray:
        """(H, W, 3) float64 camera-frame ray directions with z = 1 (depth z gives the point)."""
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        return np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], axis=-1)

    def project(self, p_cam: np.ndarray, min_depth_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u, v, inside) of (N, 3) camera-frame points: the nearest pixel (int64) and whether the
        point lies deeper than ``min_depth_m`` and projects into the image."""
        z = p_cam[:, 2]
        front = z > min_depth_m
        zs = np.where(front, z, 1.0)
        u = np.rint(p_cam[:, 0] / zs * self.fx + self.cx).astype(np.int64)
        v = np.rint(p_cam[:, 1] / zs * self.fy + self.cy).astype(np.int64)
        return u, v, front & (u >= 0) & (u < self.width) & (v >= 0) & (v < self.height)

    def to_dict(self) -> dict:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy, "width": self.width, "height": self.height}


@dataclass(frozen=True, eq=False)
class RGBDFrame:
    """One posed RGB-D frame.

    color: (H, W, 3) uint8 RGB. depth_m: (H, W) float32 metres along the optical axis, 0 = no
    return. T_world_cam: (4, 4) float64 camera-to-world (OpenCV camera). instance: optional
    (H, W) uint16 instance ids (0 = none).
    """

    index: int
    name: str
    color: np.ndarray
    depth_m: np.ndarray
    T_world_cam: np.ndarray
    instance: np.ndarray | None = None
    timestamp_s: float | None = None


@dataclass(frozen=True, eq=False)
class RGBDSequence:
    """A posed RGB-D sequence whose frames are produced lazily by ``load_frame(i)``.

    poses: (N, 4, 4) float64 T_world_cam of every frame (small, kept in memory).
    instance_names: instance id -> ground-truth object name, when known (virtual captures).
    source: free provenance (JSON-able), e.g. the scene and capture config of a virtual capture.
    reader: how a layout reader interpreted the folder (JSON-able): layout name, depth scale,
    intrinsics source, pose convention, the rotation that made the world Z-up, frames left out.
    """

    intrinsics: CameraIntrinsics
    frame_names: tuple[str, ...]
    poses: np.ndarray
    load_frame: Callable[[int], RGBDFrame] = field(repr=False)
    has_instance: bool = False
    instance_names: Mapping[int, str] = field(default_factory=dict)
    timestamps_s: tuple[float | None, ...] | None = None
    source: Mapping[str, Any] = field(default_factory=dict)
    root: Path | None = None
    reader: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.frame_names) == 0:
            raise InputError(f"sequence{_at(self.root)}: no frames")
        if len(set(self.frame_names)) != len(self.frame_names):
            dupes = sorted({n for n in self.frame_names if self.frame_names.count(n) > 1})
            raise InputError(f"sequence{_at(self.root)}: duplicate frame names {dupes[:5]}")
        poses = np.asarray(self.poses, dtype=np.float64)
        if poses.shape != (len(self.frame_names), 4, 4):
            raise InputError(f"sequence{_at(self.root)}: expected ({len(self.frame_names)}, 4, 4) poses, got {poses.shape}")

    def __len__(self) -> int:
        return len(self.frame_names)

    def __iter__(self) -> Iterator[RGBDFrame]:
        for i in range(len(self)):
            yield self.load_frame(i)

    def frame(self, index: int) -> RGBDFrame:
        if not 0 <= index < len(self):
            raise IndexError(f"frame {index} out of range for a sequence of {len(self)} frames")
        return self.load_frame(index)

    def with_world(self, T_new_old: np.ndarray, **reader_info: Any) -> "RGBDSequence":
        """The same frames with every pose mapped by ``T_new_old`` (4 x 4 rigid): T_new_cam = T_new_old T_old_cam.

        ``reader_info`` is merged into ``reader`` (e.g. why the world changed).
        """
        T = np.asarray(T_new_old, dtype=np.float64)
        poses = np.einsum("ij,njk->nik", T, np.asarray(self.poses, dtype=np.float64))
        load = self.load_frame

        def load_moved(i: int) -> RGBDFrame:
            return replace(load(i), T_world_cam=poses[i])

        return replace(self, poses=poses, load_frame=load_moved, reader={**self.reader, **reader_info})

    @classmethod
    def from_frames(
        cls,
        intrinsics: CameraIntrinsics,
        frames: Sequence[RGBDFrame],
        instance_names: Mapping[int, str] | None = None,
        source: Mapping[str, Any] | None = None,
    ) -> "RGBDSequence":
        """An in-memory sequence (frames already loaded)."""
        frames = list(frames)
        if not frames:
            raise InputError("sequence: no frames")
        return cls(
            intrinsics=intrinsics,
            frame_names=tuple(f.name for f in frames),
            poses=np.stack([np.asarray(f.T_world_cam, dtype=np.float64) for f in frames]),
            load_frame=lambda i: frames[i],
            has_instance=all(f.instance is not None for f in frames),
            instance_names=dict(instance_names or {}),
            timestamps_s=tuple(f.timestamp_s for f in frames),
            source=dict(source or {}),
        )


def _at(root: Path | None) -> str:
    return f" {root}" if root is not None else ""
