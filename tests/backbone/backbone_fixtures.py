"""Analytic O-Voxel-like inputs for the backbone tests (independent of funart.ovoxel).

``sdf_ovoxel`` samples a signed distance function at the cell corners of an R^3 grid over
[-0.5, 0.5]^3 and builds what the SC-VAE reads: active cells = the 4 cells around every crossed
grid edge, dual vertex = clamped centroid of the crossings on the cell's 12 edges, flag a = the
cell's max-corner a-edge is crossed (TRELLIS.2's convention).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funart.backbone.scvae import DecoderConfig, EncoderConfig


@dataclass(frozen=True)
class SimpleOVoxel:
    coords: np.ndarray  # (N, 3) int32
    vertices: np.ndarray  # (N, 3) float32 in [0, 1]
    flags: np.ndarray  # (N, 3) bool
    resolution: int


def sphere_sdf(centre=(0.0, 0.0, 0.0), radius=0.3):
    c = np.asarray(centre, dtype=np.float64)
    return lambda p: np.linalg.norm(p - c, axis=-1) - radius


def box_sdf(centre=(0.0, 0.0, 0.0), half=(0.3, 0.2, 0.25)):
    c, h = np.asarray(centre, dtype=np.float64), np.asarray(half, dtype=np.float64)

    def f(p):
        q = np.abs(p - c) - h
        return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)

    return f


def union_sdf(*fs):
    return lambda p: np.min(np.stack([f(p) for f in fs]), axis=0)


def sdf_ovoxel(sdf, resolution: int) -> SimpleOVoxel:
    r = resolution
    g = np.arange(r + 1) / r - 0.5
    P = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1)  # corners [R+1]^3 x 3
    d = sdf(P.reshape(-1, 3)).reshape(r + 1, r + 1, r + 1)
    d = np.where(d == 0, 1e-9, d)
    sums = np.zeros((r, r, r, 3))
    counts = np.zeros((r, r, r))
    active = np.zeros((r, r, r), dtype=bool)
    flags = np.zeros((r, r, r, 3), dtype=bool)
    for a in range(3):
        sl0 = [slice(None)] * 3
        sl1 = [slice(None)] * 3
        sl0[a], sl1[a] = slice(0, r), slice(1, r + 1)
        d0, d1 = d[tuple(sl0)], d[tuple(sl1)]
        crossed = (d0 < 0) != (d1 < 0)  # edges from corner c to c + e_a; shape with R along a
        lam = np.where(crossed, d0 / np.where(crossed, d0 - d1, 1.0), 0.0)
        idx = np.argwhere(crossed)  # corner indices (i, j, k), i along a in [0, R)
        b, c = [ax for ax in range(3) if ax != a]
        for db in (0, 1):
            for dc in (0, 1):
                cell = idx.copy()
                cell[:, b] -= db
                cell[:, c] -= dc
                ok = (cell[:, b] >= 0) & (cell[:, b] < r) & (cell[:, c] >= 0) & (cell[:, c] < r)
                ce, src = cell[ok], idx[ok]
                local = np.zeros((len(ce), 3))
                local[:, a] = lam[tuple(src.T)]
                local[:, b] = db
                local[:, c] = dc
                np.add.at(sums, tuple(ce.T), local)
                np.add.at(counts, tuple(ce.T), 1)
                active[tuple(ce.T)] = True
                if db == 1 and dc == 1:  # the edge is this cell's max-corner a-edge
                    flags[tuple(ce.T) + (a,)] = True
    coords = np.argwhere(active)
    verts = sums[tuple(coords.T)] / counts[tuple(coords.T)][:, None]
    return SimpleOVoxel(
        coords=coords.astype(np.int32),
        vertices=np.clip(verts, 0, 1).astype(np.float32),
        flags=flags[tuple(coords.T)],
        resolution=r,
    )


# Tiny SC-VAE configs: a few thousand parameters, so a forward / backward pass takes milliseconds.
def tiny_encoder_config(channels=(8, 16, 32), blocks=(0, 1, 1), latent=4) -> EncoderConfig:
    return EncoderConfig.convnext(channels, blocks, latent, use_fp16=True)


def tiny_decoder_config(channels=(32, 16, 8), blocks=(1, 1, 0), latent=4, resolution=16) -> DecoderConfig:
    return DecoderConfig.convnext(resolution, channels, blocks, latent, use_fp16=True)
