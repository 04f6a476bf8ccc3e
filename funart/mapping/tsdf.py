"""An instance-labelled TSDF on a sparse voxel-block grid (numpy, vectorised per frame).

Grid: voxel (i, j, k) has its centre at world (i, j, k) x ``voxel_size_m``; voxels live in
blocks of ``block_voxels``^3, allocated on demand where a depth frame sees a surface. Blocks are
found through a sorted array of packed int64 block keys (``np.searchsorted``), so every
operation is a handful of array passes, never a per-voxel Python loop.

Per voxel:
- ``tsdf`` (float32, metres): truncated projective signed distance, positive in front of the
  surface (free space), negative behind it, clamped to [-truncation_m, truncation_m];
- ``weight`` (float32): integration weight (number of observations, capped at ``max_weight``:
  a running average that still adapts);
- a label "running mode": ``label_slots`` (label, votes) pairs updated with the Space-Saving
  rule (a vote for a label in a slot adds to it; otherwise it replaces the slot with the fewest
  votes and takes its count + 1). The fused label is the slot with the most votes: exactly the
  mode when a voxel sees at most ``label_slots`` distinct labels, the usual case. Label 0
  (background / none) votes like any other, so mask bleeding at silhouettes is outvoted.

Integration of one frame (KinectFusion-style, voxel-centric): allocate the blocks touched by the
truncation band around every valid depth pixel (rays sampled from z - trunc to z + trunc); then
project every voxel of those blocks into the image (nearest pixel), sdf = depth - z_voxel; voxels
with sdf < -trunc (occluded) are left alone; the others get tsdf <- weighted mean of
min(sdf, trunc); voxels within the band (|sdf| < trunc) vote the pixel's label when a label image
is given. Behind the surface the observation weight drops linearly from 1 at sdf = -1 voxel to 0
at -trunc (``weight_dropoff``, as in voxblox): a voxel just past an object's edge that a view sees
"behind" that edge must not outweigh the views that see it as free space, or the surface grows
a false rim.

Distances are projective (along the optical axis, as in KinectFusion / open3d): exact at the
surface, and larger than the Euclidean distance away from it by up to 1 / cos(viewing angle);
the zero level set, which is what surfaces and O-Voxels use, is unaffected.

Surfaces (zero crossings, cleaned instance labels, normals) are extracted by
``funart.mapping.surface``; block keys are ``funart.mapping.keys``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from funart.datasets.rgbd import CameraIntrinsics
from funart.errors import ConfigError, InputError
from funart.mapping.keys import pack_coords, unpack_keys
from funart.mapping.surface import SurfaceConfig, SurfaceCrossings, clean_instance_labels, edge_crossings

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class TSDFConfig:
    """Voxel grid and integration parameters. Units in names."""

    voxel_size_m: float = 0.01
    truncation_voxels: float = 4.0
    block_voxels: int = 8
    min_depth_m: float = 0.1
    max_depth_m: float = 5.0
    max_weight: float = 255.0
    label_slots: int = 3
    weight_dropoff: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.voxel_size_m) and self.voxel_size_m > 0):
            raise ConfigError(f"TSDFConfig.voxel_size_m: expected > 0, got {self.voxel_size_m!r}")
        if not (math.isfinite(self.truncation_voxels) and self.truncation_voxels >= 1):
            raise ConfigError(f"TSDFConfig.truncation_voxels: expected >= 1 (3-4 is usual), got {self.truncation_voxels!r}")
        if self.block_voxels not in (4, 8, 16):
            raise ConfigError(f"TSDFConfig.block_voxels: expected 4, 8 or 16, got {self.block_voxels!r}")
        if not 0 <= self.min_depth_m < self.max_depth_m:
            raise ConfigError(f"TSDFConfig: expected 0 <= min_depth_m < max_depth_m, got {self.min_depth_m}, {self.max_depth_m}")
        if not self.max_weight >= 1:
            raise ConfigError(f"TSDFConfig.max_weight: expected >= 1, got {self.max_weight!r}")
        if not 1 <= self.label_slots <= 8:
            raise ConfigError(f"TSDFConfig.label_slots: expected 1..8, got {self.label_slots!r}")

    @property
    def truncation_m(self) -> float:
        return self.truncation_voxels * self.voxel_size_m


@dataclass(frozen=True)
class InstanceMeta:
    """What the map knows about one instance besides its voxels."""

    frames_seen: int = 0
    gt_instance: int | None = None
    gt_name: str | None = None
    gt_fraction: float | None = None


class InstanceTSDF:
    """Sparse instance-labelled TSDF (see the module docstring).

    The contract other stages rely on: ``voxel_size_m``, ``truncation_m``, ``sample``,
    ``instance_ids`` and ``surface_points``.
    """

    def __init__(self, config: TSDFConfig | None = None, surface: SurfaceConfig | None = None):
        self.config = config or TSDFConfig()
        self.surface_config = surface or SurfaceConfig()
        B = self.config.block_voxels
        self._B = B
        self._B3 = B**3
        g = np.arange(B)
        self._local = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3).astype(np.int64)  # [B3, 3]
        self._keys = np.zeros(0, dtype=np.int64)  # sorted block keys
        self._rows = np.zeros(0, dtype=np.int64)  # storage row of each sorted key
        self._n = 0
        self._alloc(0)
        self.frames_integrated = 0
        self.instance_meta: dict[int, InstanceMeta] = {}
        self.source: dict = {}
        self._cache: dict = {}

    # -- contract ----------------------------------------------------------------------------
    @property
    def voxel_size_m(self) -> float:
        return self.config.voxel_size_m

    @property
    def truncation_m(self) -> float:
        return self.config.truncation_m

    def sample(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) float world points -> (tsdf (N,) float32 metres, observed (N,) bool).

        Trilinear interpolation of the voxel TSDF (voxel centres at integer multiples of the
        voxel size). ``observed`` is False unless all 8 surrounding voxels have weight > 0;
        there the returned tsdf is +truncation_m (unobserved space never creates geometry).
        """
        p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(p)):
            raise InputError("InstanceTSDF.sample: points must be finite")
        if self._n == 0:
            return np.full(len(p), self.truncation_m, dtype=np.float32), np.zeros(len(p), dtype=bool)
        u = p / self.voxel_size_m
        i0 = np.floor(u).astype(np.int64)
        f = u - i0
        tsdf = np.zeros(len(p), dtype=np.float64)
        observed = np.ones(len(p), dtype=bool)
        for dx in (0, 1):
            wx = f[:, 0] if dx else 1.0 - f[:, 0]
            for dy in (0, 1):
                wy = f[:, 1] if dy else 1.0 - f[:, 1]
                for dz in (0, 1):
                    wz = f[:, 2] if dz else 1.0 - f[:, 2]
                    flat = self.lookup(i0 + np.array([dx, dy, dz]))
                    ok = flat >= 0
                    safe = np.where(ok, flat, 0)
                    w = np.where(ok, self._weight.reshape(-1)[safe], 0.0)
                    d = np.where(ok, self._tsdf.reshape(-1)[safe], 0.0)
                    observed &= w > 0
                    tsdf += wx * wy * wz * d
        out = np.where(observed, tsdf, self.truncation_m).astype(np.float32)
        return out, observed

    def instance_ids(self) -> np.ndarray:
        """(K,) int64 sorted instance labels (> 0) that have a surface after cleaning."""
        return np.asarray(sorted(self._instances()), dtype=np.int64)

    def surface_points(self, instance_id: int) -> np.ndarray:
        """(M, 3) float64 world surface points (m) of one instance, small components removed.

        Zero crossings of the trilinear TSDF on grid edges carrying the instance's fused label.
        An unknown id gives an empty (0, 3) array.
        """
        pts = self._instances().get(int(instance_id))
        return np.zeros((0, 3)) if pts is None else pts.copy()

    # -- storage -----------------------------------------------------------------------------
    def _alloc(self, capacity: int) -> None:
        K, B3 = self.config.label_slots, self._B3
        if capacity == 0:
            self._coords = np.zeros((0, 3), dtype=np.int32)
            self._tsdf = np.zeros((0, B3), dtype=np.float32)
            self._weight = np.zeros((0, B3), dtype=np.float32)
            self._slot_label = np.zeros((0, B3, K), dtype=np.uint16)
            self._slot_count = np.zeros((0, B3, K), dtype=np.float32)
            return
        grow = capacity - len(self._tsdf)
        self._coords = np.concatenate([self._coords, np.zeros((grow, 3), np.int32)])
        self._tsdf = np.concatenate([self._tsdf, np.zeros((grow, B3), np.float32)])
        self._weight = np.concatenate([self._weight, np.zeros((grow, B3), np.float32)])
        self._slot_label = np.concatenate([self._slot_label, np.zeros((grow, B3, K), np.uint16)])
        self._slot_count = np.concatenate([self._slot_count, np.zeros((grow, B3, K), np.float32)])

    @property
    def n_blocks(self) -> int:
        return self._n

    @property
    def n_voxels_observed(self) -> int:
        return int(np.count_nonzero(self._weight[: self._n] > 0))

    @property
    def nbytes(self) -> int:
        """Bytes held by the voxel storage (allocated capacity)."""
        return sum(a.nbytes for a in (self._coords, self._tsdf, self._weight, self._slot_label, self._slot_count, self._keys, self._rows))

    def _block_rows(self, block_coords: np.ndarray, create: bool) -> np.ndarray:
        """Storage rows of (M, 3) block coordinates (unique); -1 for absent ones unless ``create``."""
        keys = pack_coords(block_coords)
        if len(self._keys):
            pos = np.minimum(np.searchsorted(self._keys, keys), len(self._keys) - 1)
            found = self._keys[pos] == keys
            rows = np.where(found, self._rows[pos], -1)
        else:
            found = np.zeros(len(keys), dtype=bool)
            rows = np.full(len(keys), -1, dtype=np.int64)
        if create and not found.all():
            new = ~found
            m = int(new.sum())
            if self._n + m > len(self._tsdf):
                self._alloc(max(2 * len(self._tsdf), self._n + m, 64))
            new_rows = np.arange(self._n, self._n + m, dtype=np.int64)
            self._coords[new_rows] = block_coords[new]
            self._n += m
            rows[new] = new_rows
            all_keys = np.concatenate([self._keys, keys[new]])
            order = np.argsort(all_keys, kind="stable")
            self._keys = all_keys[order]
            self._rows = np.concatenate([self._rows, new_rows])[order]
            self._cache.clear()
        return rows

    # A dense table of block rows over the blocks' bounding box makes lookups O(1) per query
    # (sample() is called a lot by the O-Voxel converter); huge sparse maps keep the sorted keys.
    _DENSE_MAX_CELLS = 1 << 25

    def _dense_index(self) -> tuple[np.ndarray, np.ndarray] | None:
        if "dense" in self._cache:
            return self._cache["dense"]
        out = None
        if self._n:
            c = self._coords[: self._n].astype(np.int64)
            lo = c.min(axis=0)
            shape = c.max(axis=0) - lo + 1
            if int(np.prod(shape)) <= self._DENSE_MAX_CELLS:
                table = np.full(tuple(shape), -1, dtype=np.int32)
                table[tuple((c - lo).T)] = np.arange(self._n, dtype=np.int32)
                out = (lo, table)
        self._cache["dense"] = out
        return out

    def lookup(self, voxel_coords: np.ndarray) -> np.ndarray:
        """(N, 3) int voxel coordinates -> (N,) int64 flat storage indices, -1 where not allocated."""
        v = np.asarray(voxel_coords, dtype=np.int64).reshape(-1, 3)
        B = self._B
        if self._n == 0:
            return np.full(len(v), -1, dtype=np.int64)
        shift = B.bit_length() - 1  # B is a power of two: >> is a floor division, & the remainder
        b = v >> shift
        local = v & (B - 1)
        dense = self._dense_index()
        if dense is not None:
            lo, table = dense
            rel = b - lo
            inside = np.all((rel >= 0) & (rel < table.shape), axis=1)
            rows = np.full(len(v), -1, dtype=np.int64)
            ri = rel[inside]
            rows[inside] = table[ri[:, 0], ri[:, 1], ri[:, 2]]
            found = rows >= 0
        else:
            keys = pack_coords(b)
            pos = np.minimum(np.searchsorted(self._keys, keys), len(self._keys) - 1)
            found = self._keys[pos] == keys
            rows = self._rows[pos]
        flat = rows * self._B3 + (local[:, 0] * B + local[:, 1]) * B + local[:, 2]
        return np.where(found, flat, -1)

    def voxel_coords(self, flat: np.ndarray) -> np.ndarray:
        """(N,) flat storage indices -> (N, 3) int64 voxel coordinates."""
        flat = np.asarray(flat, dtype=np.int64)
        return self._coords[flat // self._B3].astype(np.int64) * self._B + self._local[flat % self._B3]

    def observed_voxels(self) -> np.ndarray:
        """(M,) int64 flat indices of every voxel with weight > 0."""
        return np.flatnonzero(self._weight[: self._n].reshape(-1) > 0)

    def tsdf_at(self, flat: np.ndarray) -> np.ndarray:
        return self._tsdf.reshape(-1)[flat]

    def weight_at(self, flat: np.ndarray) -> np.ndarray:
        return self._weight.reshape(-1)[flat]

    def labels_at(self, flat: np.ndarray) -> np.ndarray:
        """(N,) int64 fused label (slot with the most votes; 0 when no votes) of flat voxels."""
        flat = np.asarray(flat, dtype=np.int64)
        K = self.config.label_slots
        counts = self._slot_count.reshape(-1, K)[flat]
        labels = self._slot_label.reshape(-1, K)[flat]
        best = np.argmax(counts, axis=1)
        lab = labels[np.arange(len(flat)), best].astype(np.int64)
        return np.where(counts[np.arange(len(flat)), best] > 0, lab, 0)

    def label_votes_at(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, K) slot labels and (N, K) vote counts of flat voxels."""
        K = self.config.label_slots
        return self._slot_label.reshape(-1, K)[flat], self._slot_count.reshape(-1, K)[flat]

    def set_labels(self, flat: np.ndarray, labels: np.ndarray) -> None:
        """Overwrite the fused label of voxels (a 3D segmenter's output); other slots are cleared."""
        flat = np.asarray(flat, dtype=np.int64)
        labels = np.asarray(labels, dtype=np.int64)
        if labels.min(initial=0) < 0 or labels.max(initial=0) > 65535:
            raise InputError("InstanceTSDF.set_labels: labels must be in 0..65535")
        K = self.config.label_slots
        sl = self._slot_label.reshape(-1, K)
        sc = self._slot_count.reshape(-1, K)
        sl[flat] = 0
        sc[flat] = 0.0
        sl[flat, 0] = labels.astype(np.uint16)
        sc[flat, 0] = 1.0
        self._cache.clear()

    def clear_labels(self) -> None:
        """Forget every label vote (before a 3D segmenter relabels the map)."""
        self._slot_label[:] = 0
        self._slot_count[:] = 0.0
        self._cache.clear()

    # -- integration -------------------------------------------------------------------------
    def _frame_blocks(self, depth: np.ndarray, valid: np.ndarray, T: np.ndarray, intr: CameraIntrinsics) -> np.ndarray:
        """(M, 3) unique block coordinates touched by the truncation band of this frame."""
        cfg = self.config
        block_m = cfg.voxel_size_m * self._B
        stride = max(1, int(min(intr.fx, intr.fy) * block_m / (2.0 * cfg.max_depth_m)))
        vs_, us_ = np.nonzero(valid[::stride, ::stride])
        vs_, us_ = vs_ * stride, us_ * stride
        z = depth[vs_, us_].astype(np.float64)
        rays = np.stack([(us_ - intr.cx) / intr.fx, (vs_ - intr.cy) / intr.fy, np.ones_like(z)], axis=1)
        trunc = cfg.truncation_m
        steps = max(2, int(math.ceil(2 * trunc / (0.5 * block_m))))
        offs = np.linspace(-trunc, trunc, steps + 1)
        pts_cam = rays[:, None, :] * (z[:, None] + offs[None, :])[..., None]  # [P, S, 3]
        pts = pts_cam.reshape(-1, 3) @ T[:3, :3].T + T[:3, 3]
        vox = np.rint(pts / cfg.voxel_size_m).astype(np.int64)
        blocks = np.floor_divide(vox, self._B)
        return unpack_keys(np.unique(pack_coords(blocks)))

    def integrate(
        self,
        depth_m: np.ndarray,
        T_world_cam: np.ndarray,
        intrinsics: CameraIntrinsics,
        labels: np.ndarray | None = None,
        weight: float = 1.0,
    ) -> int:
        """Fuse one depth frame (and its label image). Returns the number of voxels updated.

        depth_m: (H, W) float metres along the optical axis, 0 = no return.
        T_world_cam: (4, 4) camera-to-world, OpenCV camera. labels: optional (H, W) uint16.
        """
        cfg = self.config
        depth = np.asarray(depth_m, dtype=np.float32)
        if depth.shape != intrinsics.shape:
            raise InputError(f"InstanceTSDF.integrate: depth shape {depth.shape} does not match the intrinsics {intrinsics.shape}")
        if labels is not None and np.shape(labels) != intrinsics.shape:
            raise InputError(f"InstanceTSDF.integrate: label image shape {np.shape(labels)} does not match the intrinsics {intrinsics.shape}")
        T = np.asarray(T_world_cam, dtype=np.float64)
        valid = np.isfinite(depth) & (depth > cfg.min_depth_m) & (depth < cfg.max_depth_m)
        self.frames_integrated += 1
        if not valid.any():
            return 0
        self._cache.clear()
        blocks = self._frame_blocks(depth, valid, T, intrinsics)
        rows = self._block_rows(blocks, create=True)
        B3, vs, trunc = self._B3, cfg.voxel_size_m, np.float32(cfg.truncation_m)
        # voxel centres of the frame's blocks in the camera frame: block origin + local offset,
        # each rotated once (R^T (p - t) as row vectors), float32 is plenty at 1 cm
        R = T[:3, :3]
        origin_cam = ((self._coords[rows].astype(np.float64) * (self._B * vs) - T[:3, 3]) @ R).astype(np.float32)  # [nb, 3]
        local_cam = ((self._local * vs) @ R).astype(np.float32)  # [B3, 3]
        x = (origin_cam[:, 0:1] + local_cam[None, :, 0]).reshape(-1)  # [nb * B3]
        y = (origin_cam[:, 1:2] + local_cam[None, :, 1]).reshape(-1)
        z = (origin_cam[:, 2:3] + local_cam[None, :, 2]).reshape(-1)
        idx = np.flatnonzero(z > cfg.min_depth_m)
        zi = z[idx]
        # clip before the cast: points just in front of the camera project far outside
        u = np.rint(np.clip(x[idx] / zi * np.float32(intrinsics.fx) + np.float32(intrinsics.cx), -2, intrinsics.width + 1)).astype(np.int32)
        v = np.rint(np.clip(y[idx] / zi * np.float32(intrinsics.fy) + np.float32(intrinsics.cy), -2, intrinsics.height + 1)).astype(np.int32)
        inside = (u >= 0) & (u < intrinsics.width) & (v >= 0) & (v < intrinsics.height)
        idx, u, v = idx[inside], u[inside], v[inside]
        pix = v.astype(np.int64) * intrinsics.width + u
        ok = valid.reshape(-1)[pix]
        idx, pix = idx[ok], pix[ok]
        sdf = depth.reshape(-1)[pix] - z[idx]
        upd = sdf >= -trunc
        idx, pix, sdf = idx[upd], pix[upd], sdf[upd]
        flat = rows[idx // B3] * B3 + idx % B3
        obs = np.minimum(sdf, trunc)
        w_obs = np.full(len(sdf), np.float32(weight), dtype=np.float32)
        if cfg.weight_dropoff:
            eps = np.float32(vs)
            w_obs = np.where(sdf < -eps, w_obs * (trunc + sdf) / (trunc - eps), w_obs)
            keep = w_obs > 0
            flat, pix, sdf, obs, w_obs = flat[keep], pix[keep], sdf[keep], obs[keep], w_obs[keep]
        tsdf_f = self._tsdf.reshape(-1)
        w_f = self._weight.reshape(-1)
        w_old = w_f[flat]
        w_new = w_old + w_obs
        tsdf_f[flat] = (tsdf_f[flat] * w_old + obs * w_obs) / w_new
        w_f[flat] = np.minimum(w_new, np.float32(cfg.max_weight))
        if labels is not None:
            near = np.abs(sdf) < trunc
            self._vote(flat[near], np.asarray(labels).reshape(-1)[pix[near]].astype(np.uint16), np.float32(weight))
        return int(len(flat))

    def _vote(self, flat: np.ndarray, labels: np.ndarray, weight: np.float32) -> None:
        """Space-Saving update of the label slots of ``flat`` voxels (unique) with ``labels``."""
        K = self.config.label_slots
        sl = self._slot_label.reshape(-1, K)
        sc = self._slot_count.reshape(-1, K)
        L = sl[flat]  # [N, K]
        C = sc[flat]
        match = (L == labels[:, None]) & (C > 0)
        has = match.any(axis=1)
        j = np.where(has, np.argmax(match, axis=1), np.argmin(C, axis=1))
        r = np.arange(len(flat))
        C[r, j] = C[r, j] + weight  # matched: add; replaced: min count + weight (Space-Saving)
        L[r, j] = labels
        sl[flat] = L
        sc[flat] = C

    # -- surfaces (funart.mapping.surface) ------------------------------------------------------
    def crossings(self) -> SurfaceCrossings:
        """All zero crossings of the TSDF on grid edges (``edge_crossings``; cached until the map changes)."""
        if "crossings" not in self._cache:
            self._cache["crossings"] = edge_crossings(self)
        return self._cache["crossings"]

    def crossing_instance_labels(self) -> np.ndarray:
        """(P,) int64 instance label of every crossing after cleaning (``clean_instance_labels``; cached)."""
        if "clean_labels" not in self._cache:
            self._cache["clean_labels"] = clean_instance_labels(self.crossings(), self.surface_config)
        return self._cache["clean_labels"]

    def _instances(self) -> dict[int, np.ndarray]:
        if "instances" in self._cache:
            return self._cache["instances"]
        cr = self.crossings()
        clean = self.crossing_instance_labels()
        out = {int(lab): cr.points[clean == lab] for lab in np.unique(clean) if lab > 0}
        self._cache["instances"] = out
        return out

    # -- persistence helpers -----------------------------------------------------------------
    def state_arrays(self) -> dict[str, np.ndarray]:
        """The voxel storage (used rows only) as named arrays, for ``save_map``."""
        n = self._n
        return {
            "block_coords": self._coords[:n].copy(),
            "tsdf": self._tsdf[:n].copy(),
            "weight": self._weight[:n].copy(),
            "slot_label": self._slot_label[:n].copy(),
            "slot_count": self._slot_count[:n].copy(),
        }

    @classmethod
    def from_state(cls, config: TSDFConfig, surface: SurfaceConfig, arrays: dict[str, np.ndarray], where: str = "map") -> "InstanceTSDF":
        m = cls(config, surface)
        B3, K = m._B3, config.label_slots
        coords = np.asarray(arrays["block_coords"])
        n = len(coords)
        expected = {"block_coords": (n, 3), "tsdf": (n, B3), "weight": (n, B3), "slot_label": (n, B3, K), "slot_count": (n, B3, K)}
        for key, shape in expected.items():
            if key not in arrays:
                raise InputError(f"{where}: missing array {key!r}")
            if tuple(arrays[key].shape) != shape:
                raise InputError(f"{where}: array {key!r} has shape {tuple(arrays[key].shape)}, expected {shape}")
        if n:
            keys = pack_coords(coords)
            if len(np.unique(keys)) != n:
                raise InputError(f"{where}: duplicate voxel blocks")
            m._alloc(n)
            m._coords[:] = coords.astype(np.int32)
            m._tsdf[:] = arrays["tsdf"].astype(np.float32)
            m._weight[:] = arrays["weight"].astype(np.float32)
            m._slot_label[:] = arrays["slot_label"].astype(np.uint16)
            m._slot_count[:] = arrays["slot_count"].astype(np.float32)
            m._n = n
            order = np.argsort(keys, kind="stable")
            m._keys = keys[order]
            m._rows = np.arange(n, dtype=np.int64)[order]
        return m


__all__ = ["InstanceMeta", "InstanceTSDF", "TSDFConfig"]
