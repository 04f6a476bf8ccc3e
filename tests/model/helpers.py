"""Small inputs shared by the model tests."""

from __future__ import annotations

import numpy as np
import torch

from funart.model.tokens import TokenBatch


def random_batch(cfg, batch_size: int = 2, seed: int = 0) -> TokenBatch:
    g = torch.Generator().manual_seed(seed)
    N, L = cfg.num_surface_tokens, cfg.num_latent_tokens
    return TokenBatch(
        torch.randn(batch_size, N, cfg.f0_dim, generator=g),
        torch.rand(batch_size, N, 3, generator=g) - 0.5,
        torch.randn(batch_size, L, cfg.z_dim, generator=g),
        torch.rand(batch_size, L, 3, generator=g) - 0.5,
    )


def box_shell_points(n: int, seed: int = 0, half=(0.5, 0.3, 0.4)) -> np.ndarray:
    """(n, 3) points on the surface of a box (canonical frame)."""
    rng = np.random.default_rng(seed)
    half = np.asarray(half)
    pts = rng.uniform(-half, half, (n, 3))
    axis = rng.integers(0, 3, n)
    sign = rng.choice([-1.0, 1.0], n)
    pts[np.arange(n), axis] = sign * half[axis]
    return pts


def make_stage(class_logits: torch.Tensor, mask_logits: torch.Tensor, **fields):
    """A StageOutput from (B, K, 4) class and (B, K, N) mask logits; other heads default to zeros."""
    from funart.model.config import FINE_LABELS
    from funart.model.outputs import StageOutput

    B, K, _ = class_logits.shape
    axis = torch.zeros(B, K, 3)
    axis[..., 2] = 1.0
    defaults = dict(
        axis=axis,
        origin=torch.zeros(B, K, 3),
        range_centre=torch.zeros(B, K),
        range_half_width=torch.zeros(B, K),
        score_logits=torch.zeros(B, K),
        cardinal_logits=torch.zeros(B, K, 3),
        label_logits=torch.zeros(B, K, len(FINE_LABELS)),
    )
    defaults.update(fields)
    return StageOutput(class_logits=class_logits, mask_logits=mask_logits, **defaults)


def make_targets(masks, classes, axis=None, origin=None, limits=None, labels=None):
    """ObjectTargets for G instances on N tokens (masks (G, N) 0/1) through the real gathering code."""
    from funart.model.targets import InstanceTargets, object_targets

    masks = np.asarray(masks, dtype=bool)
    G, N = masks.shape
    classes = np.asarray(classes)
    axis = np.tile([0.0, 0.0, 1.0], (G, 1)) if axis is None else np.asarray(axis, float)
    inst = InstanceTargets(
        classes,
        np.full(G, -1) if labels is None else np.asarray(labels),
        axis,
        np.zeros((G, 3)) if origin is None else np.asarray(origin, float),
        np.full((G, 2), np.nan) if limits is None else np.asarray(limits, float),
    )
    part = np.full(N, -1)
    fie = np.full(N, -1)
    for g in range(G):
        if classes[g] == 2:
            fie[masks[g]] = g
        else:
            part[masks[g]] = g
    return object_targets(inst, part, fie, np.arange(N))
