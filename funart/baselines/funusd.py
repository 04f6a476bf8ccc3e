"""FunUSD-style ablation: the FunArt decoder on a plain sparse-conv encoder trained from scratch.

Instead of frozen generative SC-VAE features, a small submanifold sparse-conv network
(``PlainSparseEncoder``: stem + residual 3x3x3 blocks over the O-Voxel's cells, input = the
SC-VAE's own per-cell input [dual vertex - 0.5, flags - 0.5]) produces the per-cell surface
features F (one row per O-Voxel cell, like F0) and latent tokens Z (mean-pooled features of the
cells of each coarse cell, stride ``latent_stride``, like the SC-VAE's R/16 latents). Encoder and
decoder (``FunArtPredictor``, same config) are trained together with the same criterion, token
selection, schedule and motion warm-up as ``funart.train``; only the gradient path through the
encoder is new, which the frozen-feature ``Trainer`` does not have (it trains on cached tokens).

At inference ``FunUSDExtractor`` plays the backbone's role (O-Voxel -> features with the fields
of ``BackboneFeatures``), so ``funart.pipeline.methods.DecoderMethod`` runs it unchanged.

torch is imported at module level: import this module only where it is used.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from funart.backbone.conv import SubMConv3d
from funart.backbone.sparse import SparseVoxelTensor

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EncoderConfig:
    width: int = 32
    depth: int = 3
    """residual blocks after the stem (receptive field 3 + 2 * depth cells)."""
    latent_stride: int = 8


class PlainSparseEncoder(nn.Module):
    """O-Voxel cells -> (F (N, f0_dim), Z (L, z_dim)) with L = occupied coarse cells."""

    def __init__(self, f0_dim: int, z_dim: int, config: EncoderConfig = EncoderConfig()):
        super().__init__()
        w = config.width
        self.config = config
        self.stem = SubMConv3d(6, w)
        self.blocks = nn.ModuleList(SubMConv3d(w, w) for _ in range(config.depth))
        self.norms = nn.ModuleList(nn.LayerNorm(w) for _ in range(config.depth))
        self.f_out = nn.Sequential(nn.LayerNorm(w), nn.Linear(w, f0_dim))
        self.z_out = nn.Sequential(nn.LayerNorm(w), nn.Linear(w, z_dim))

    def forward(self, coords: torch.Tensor, feats: torch.Tensor, resolution: int, groups: torch.Tensor, num_groups: int):
        """coords (N, 3) int64 cells, feats (N, 6), groups (N,) coarse-cell index of every cell."""
        x = SparseVoxelTensor.from_batch([coords], [feats], resolution)
        h = self.stem(x).feats
        for conv, norm in zip(self.blocks, self.norms):
            h = h + conv(x.replace(torch.nn.functional.gelu(norm(h)))).feats  # pre-norm residual block
        pooled = torch.zeros(num_groups, h.shape[1], dtype=h.dtype, device=h.device).index_add_(0, groups, h)
        counts = torch.bincount(groups, minlength=num_groups).clamp_min(1).to(h.dtype)[:, None]
        return self.f_out(h), self.z_out(pooled / counts)


def coarse_groups(coords: np.ndarray, positions_canonical: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """(N,) coarse-cell index of every cell and (L, 3) mean canonical position of each coarse cell."""
    keys = (np.asarray(coords, np.int64) // stride) @ np.array([1 << 20, 1 << 10, 1], dtype=np.int64)
    uniq, groups = np.unique(keys, return_inverse=True)
    pos = np.zeros((len(uniq), 3))
    np.add.at(pos, groups, positions_canonical)
    pos /= np.bincount(groups, minlength=len(uniq))[:, None]
    return groups.astype(np.int64), pos.astype(np.float32)


@dataclass
class EncoderInput:
    """What the encoder reads of one O-Voxel (numpy)."""

    coords: np.ndarray
    feats: np.ndarray
    positions: np.ndarray  # canonical (N, 3)
    groups: np.ndarray
    latent_pos: np.ndarray
    resolution: int

    @classmethod
    def from_ovoxel(cls, ov, stride: int) -> "EncoderInput":
        pos = ov.positions_canonical().astype(np.float32)
        groups, lpos = coarse_groups(ov.coords, pos, stride)
        return cls(np.asarray(ov.coords, np.int64), ov.vae_input(), pos, groups, lpos, ov.resolution)

    def encode(self, encoder: PlainSparseEncoder, device) -> tuple[torch.Tensor, torch.Tensor]:
        t = lambda a, dt=torch.float32: torch.as_tensor(a, dtype=dt, device=device)  # noqa: E731
        return encoder(t(self.coords, torch.int64), t(self.feats), self.resolution, t(self.groups, torch.int64), len(self.latent_pos))


@dataclass
class _Features:
    """Duck-typed ``funart.backbone.BackboneFeatures`` (canonical positions)."""

    z: np.ndarray
    z_positions: np.ndarray
    f0: np.ndarray
    f0_positions: np.ndarray


class FunUSDExtractor:
    """O-Voxel -> features through a trained ``PlainSparseEncoder`` (the backbone's interface)."""

    def __init__(self, encoder: PlainSparseEncoder, device="cpu"):
        self.encoder = encoder.to(device).eval()
        self.device = torch.device(device)

    @torch.no_grad()
    def __call__(self, ov) -> _Features:
        inp = EncoderInput.from_ovoxel(ov, self.encoder.config.latent_stride)
        f, z = inp.encode(self.encoder, self.device)
        return _Features(z.cpu().numpy(), inp.latent_pos, f.cpu().numpy(), inp.positions)


@dataclass
class FunUSDExample:
    """One training object: encoder input, selected token indices and targets."""

    name: str
    inp: EncoderInput
    surface_index: np.ndarray
    latent_index: np.ndarray
    targets: object  # funart.model.targets.ObjectTargets


def make_example(name: str, ov, instances, part_instance: np.ndarray, fie_instance: np.ndarray, model_cfg, stride: int,
                 surface_index: np.ndarray | None = None) -> FunUSDExample:
    """Token selection (the same FPS as ``funart.train``) and targets for one labelled O-Voxel.

    ``surface_index``: a surface selection already made for this O-Voxel's cells (e.g. the cached
    one of the frozen-feature route; the same FPS over the same positions), to skip the FPS.
    """
    from funart.model.targets import object_targets
    from funart.model.tokens import ObjectTokens, select_tokens

    inp = EncoderInput.from_ovoxel(ov, stride)
    dummy = ObjectTokens(np.zeros((len(inp.positions), 1), np.float32), inp.positions, np.zeros((len(inp.latent_pos), 1), np.float32), inp.latent_pos)
    if surface_index is None:
        sel = select_tokens(dummy, model_cfg.num_surface_tokens, model_cfg.num_latent_tokens)
        surface_index, latent_index = sel.surface_index, sel.latent_index
    else:
        import torch

        from funart.model.tokens import farthest_point_sampling

        latent_index = farthest_point_sampling(torch.from_numpy(inp.latent_pos), model_cfg.num_latent_tokens).numpy()
    targets = object_targets(instances, part_instance, fie_instance, surface_index)
    return FunUSDExample(name, inp, surface_index, latent_index, targets)


def _batch(examples: list[FunUSDExample], encoder: PlainSparseEncoder, device):
    from funart.model.tokens import TokenBatch

    f0, f0_pos, z, z_pos = [], [], [], []
    for ex in examples:
        f, lat = ex.inp.encode(encoder, device)
        si = torch.as_tensor(ex.surface_index, device=device)
        li = torch.as_tensor(ex.latent_index, device=device)
        f0.append(f[si])
        z.append(lat[li])
        f0_pos.append(torch.as_tensor(ex.inp.positions[ex.surface_index], device=device))
        z_pos.append(torch.as_tensor(ex.inp.latent_pos[ex.latent_index], device=device))
    return TokenBatch(torch.stack(f0), torch.stack(f0_pos), torch.stack(z), torch.stack(z_pos)), [ex.targets.to(device) for ex in examples]


def train_funusd(
    examples: list[FunUSDExample],
    model_cfg,
    train_cfg,
    loss_weights,
    encoder_cfg: EncoderConfig = EncoderConfig(),
    max_seconds: float | None = None,
) -> tuple[PlainSparseEncoder, object, list[dict]]:
    """Train encoder + decoder from scratch (AdamW, warm-up + cosine, motion warm-up, grad clip).

    Returns (encoder, FunArtPredictor, history: one record per epoch with the mean losses).
    ``max_seconds`` stops early (recorded in the history) for tiny budgets.
    """
    from funart.model.config import resolve_device
    from funart.model.criterion import Criterion
    from funart.model.losses import motion_warmup
    from funart.model.predictor import FunArtPredictor
    from funart.train.loop import parameter_groups
    from funart.train.schedule import cosine_lr

    device = resolve_device(train_cfg.device)
    torch.manual_seed(train_cfg.seed)
    encoder = PlainSparseEncoder(model_cfg.f0_dim, model_cfg.z_dim, encoder_cfg).to(device)
    model = FunArtPredictor(model_cfg).to(device)
    params = parameter_groups(model, train_cfg.weight_decay) + parameter_groups(encoder, train_cfg.weight_decay)
    opt = torch.optim.AdamW(params, lr=train_cfg.lr)
    criterion = Criterion(loss_weights)
    steps_per_epoch = math.ceil(len(examples) / train_cfg.batch_size)
    total = train_cfg.epochs * steps_per_epoch
    step, history, t0 = 0, [], time.perf_counter()
    for epoch in range(train_cfg.epochs):
        model.train(), encoder.train()
        order = np.random.default_rng([train_cfg.seed, epoch]).permutation(len(examples))
        sums: dict[str, float] = {}
        for b in range(steps_per_epoch):
            idx = order[b * train_cfg.batch_size : (b + 1) * train_cfg.batch_size]
            lr = cosine_lr(step, total, train_cfg.lr, train_cfg.warmup_steps, train_cfg.min_lr_ratio)
            for g in opt.param_groups:
                g["lr"] = lr
            tokens, targets = _batch([examples[i] for i in idx], encoder, device)
            losses = criterion(model(tokens), targets, motion_scale=motion_warmup(epoch + b / steps_per_epoch, train_cfg.motion_warmup_epochs))
            opt.zero_grad(set_to_none=True)
            losses.total.backward()
            if train_cfg.grad_clip_norm:
                torch.nn.utils.clip_grad_norm_([p for g in params for p in g["params"]], train_cfg.grad_clip_norm)
            opt.step()
            step += 1
            for k, v in losses.as_floats().items():
                sums[k] = sums.get(k, 0.0) + v
        history.append({"epoch": epoch, "step": step, **{f"train_{k}": v / steps_per_epoch for k, v in sums.items()},
                        "seconds": time.perf_counter() - t0})
        log.info("funusd epoch %d: train %.4f", epoch, history[-1].get("train_total", float("nan")))
        if max_seconds is not None and time.perf_counter() - t0 > max_seconds:
            history[-1]["stopped_early"] = True
            break
    return encoder.eval(), model.eval(), history


__all__ = ["EncoderConfig", "EncoderInput", "FunUSDExample", "FunUSDExtractor", "PlainSparseEncoder", "coarse_groups", "make_example", "train_funusd"]
