"""TRELLIS.2-compatible shape SC-VAE (FlexiDualGridVaeEncoder / FlexiDualGridVaeDecoder).

A re-implementation from the published architecture (see shared/reference/trellis2-scvae.md),
with the official module and parameter names so an official state dict loads without
renaming (``input_layer.weight [64, 6]``, ``blocks.1.4.conv1.weight [32, 3, 3, 3, 128]``...).

Encoder: per voxel [v - 0.5, flags - 0.5] (6) -> Linear -> stages at strides 1, 2, 4, ...
(ConvNeXt blocks, then a space-to-channel res-block on every stage but the last) ->
layer norm (no affine) -> Linear -> (mean, logvar); Z = mean.
Decoder: Linear(latent -> C0) -> stages from the coarsest level (ConvNeXt blocks, then a
channel-to-space res-block on every stage but the last) -> layer norm (no affine) = F0 ->
Linear(C -> 7): vertex (1 + 2m) sigmoid - m (m = voxel_margin = 0.5), 3 flag logits,
split weight softplus.

Decoding the encoder's own output reuses the encoder's cached structure at every level, so
the decoder's full-resolution voxels (and F0 rows) are the encoder's input voxels, in order.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from funart.backbone.conv import SubMConv3d
from funart.backbone.scvae_config import (
    DECODER_NAME,
    DECODER_OUT_CHANNELS,
    ENCODER_IN_CHANNELS,
    ENCODER_NAME,
    DecoderConfig,
    EncoderConfig,
    mirrored_decoder_config,
    official_decoder_config,
    official_encoder_config,
)
from funart.backbone.sparse import (
    SparseVoxelTensor,
    c2s_structure,
    channel_to_space,
    pack_features,
    s2c_structure,
    space_to_channel,
    unpack_features,
)
from funart.errors import ConfigError, ModelError

log = logging.getLogger(__name__)

__all__ = [
    "DECODER_NAME", "ENCODER_NAME", "DecoderConfig", "DecoderOutput", "EncoderConfig", "EncoderOutput",
    "FlexiDualGridVaeDecoder", "FlexiDualGridVaeEncoder", "build_decoder", "build_encoder", "kl_divergence",
    "mirrored_decoder_config", "official_decoder_config", "official_encoder_config",
]


# -- layers ---------------------------------------------------------------------------------


class LayerNorm32(nn.LayerNorm):
    """LayerNorm computed in fp32 whatever the input dtype (parameters kept fp32)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # noqa: D102
        w = self.weight.float() if self.weight is not None else None
        b = self.bias.float() if self.bias is not None else None
        return F.layer_norm(x.float(), self.normalized_shape, w, b, self.eps).to(x.dtype)


def _maybe_checkpoint(fn, x: SparseVoxelTensor, enabled: bool):
    if enabled and torch.is_grad_enabled():
        from torch.utils.checkpoint import checkpoint

        return checkpoint(fn, x, use_reentrant=False)
    return fn(x)


class SparseConvNeXtBlock3d(nn.Module):
    """h = mlp(norm(conv(x))) + x; conv FULL 3x3x3 C -> C, norm affine eps 1e-6,
    mlp Linear(C, r C) - SiLU - Linear(r C, C). Parameters: conv, norm, mlp.0, mlp.2."""

    def __init__(self, channels: int, mlp_ratio: float = 4.0, use_checkpoint: bool = False):
        super().__init__()
        self.channels = channels
        self.use_checkpoint = bool(use_checkpoint)
        hidden = int(channels * mlp_ratio)
        self.norm = LayerNorm32(channels, elementwise_affine=True, eps=1e-6)
        self.conv = SubMConv3d(channels, channels)
        self.mlp = nn.Sequential(nn.Linear(channels, hidden), nn.SiLU(), nn.Linear(hidden, channels))

    def _forward(self, x: SparseVoxelTensor) -> SparseVoxelTensor:
        h = self.conv(x).feats
        h = self.mlp(self.norm(h))
        return x.replace(h + x.feats)

    def forward(self, x: SparseVoxelTensor) -> SparseVoxelTensor:
        return _maybe_checkpoint(self._forward, x, self.use_checkpoint)


class SparseResBlockS2C3d(nn.Module):
    """Space-to-channel downsampling res-block C -> C_out at the next coarser level.

    h = conv2(silu(norm2(S2C(conv1(silu(norm1(x))))))) + skip, conv1 C -> C_out/8 at the fine
    level, conv2 C_out -> C_out at the coarse level (zero-initialised), norm2 without affine;
    skip = S2C(x) (Nc, 8C) reshaped (Nc, C_out, 8C/C_out) and averaged over the last axis.
    """

    def __init__(self, channels: int, out_channels: int, use_checkpoint: bool = False, mlp_ratio: float = 4.0):
        super().__init__()
        del mlp_ratio  # shared block_args; unused here
        self.channels, self.out_channels = channels, out_channels
        self.use_checkpoint = bool(use_checkpoint)
        self.norm1 = LayerNorm32(channels, elementwise_affine=True, eps=1e-6)
        self.norm2 = LayerNorm32(out_channels, elementwise_affine=False, eps=1e-6)
        self.conv1 = SubMConv3d(channels, out_channels // 8)
        self.conv2 = SubMConv3d(out_channels, out_channels)
        _zero_(self.conv2)

    def _forward(self, x: SparseVoxelTensor) -> SparseVoxelTensor:
        pm = s2c_structure(x)
        h = self.conv1(x.replace(F.silu(self.norm1(x.feats))))
        h = space_to_channel(h, pm)  # [Nc, C_out]
        h = self.conv2(h.replace(F.silu(self.norm2(h.feats))))
        skip = pack_features(x.feats, pm)  # [Nc, 8C]
        skip = skip.reshape(skip.shape[0], self.out_channels, 8 * self.channels // self.out_channels).mean(-1)
        return h.replace(h.feats + skip)

    def forward(self, x: SparseVoxelTensor) -> SparseVoxelTensor:
        return _maybe_checkpoint(self._forward, x, self.use_checkpoint)


class SparseResBlockC2S3d(nn.Module):
    """Channel-to-space upsampling res-block C -> C_out at the next finer level.

    subdiv = to_subdiv(x) (Nc, 8) logits on the raw input (children with logit > 0 are created
    unless the cached encoder structure is reused); h = conv1(silu(norm1(x))) C -> 8 C_out at the
    coarse level, unpacked to the children, then conv2(silu(norm2(h))) (zero-initialised) + skip,
    skip = unpack(x) (Nf, C/8) repeated C_out/(C/8) times per channel (repeat_interleave).
    """

    def __init__(self, channels: int, out_channels: int, use_checkpoint: bool = False, mlp_ratio: float = 4.0):
        super().__init__()
        del mlp_ratio
        self.channels, self.out_channels = channels, out_channels
        self.use_checkpoint = bool(use_checkpoint)
        self.norm1 = LayerNorm32(channels, elementwise_affine=True, eps=1e-6)
        self.norm2 = LayerNorm32(out_channels, elementwise_affine=False, eps=1e-6)
        self.conv1 = SubMConv3d(channels, out_channels * 8)
        self.conv2 = SubMConv3d(out_channels, out_channels)
        _zero_(self.conv2)
        self.to_subdiv = nn.Linear(channels, 8)

    def forward(
        self, x: SparseVoxelTensor, reuse_structure: bool = True, max_voxels: int | None = None
    ) -> tuple[SparseVoxelTensor, torch.Tensor]:
        """Returns (fine tensor, subdivision logits (Nc, 8) fp32)."""
        w = self.to_subdiv.weight.float()
        b = self.to_subdiv.bias.float() if self.to_subdiv.bias is not None else None
        subdiv = F.linear(x.feats.float(), w, b)  # fp32 so the > 0 decision is stable
        if reuse_structure:
            pm, cache = c2s_structure(x, subdiv > 0)
        else:
            pm, cache = c2s_structure(_without_cache(x), subdiv > 0)
        if max_voxels is not None and pm.fine_coords.shape[0] > max_voxels:
            raise ModelError(
                f"SC-VAE decoder: predicted {pm.fine_coords.shape[0]} voxels at stride {x.stride // 2}, "
                f"more than max_voxels={max_voxels} (untrained or mismatched weights?)"
            )

        def run(x_: SparseVoxelTensor) -> SparseVoxelTensor:
            h = self.conv1(x_.replace(F.silu(self.norm1(x_.feats))))  # [Nc, 8 C_out]
            h = channel_to_space(h, pm, cache)  # [Nf, C_out]
            h = self.conv2(h.replace(F.silu(self.norm2(h.feats))))
            skip = unpack_features(x_.feats, pm)  # [Nf, C/8]
            skip = skip.repeat_interleave(self.out_channels // (self.channels // 8), dim=1)
            return h.replace(h.feats + skip)

        return _maybe_checkpoint(run, x, self.use_checkpoint), subdiv


def _without_cache(x: SparseVoxelTensor) -> SparseVoxelTensor:
    from funart.backbone.sparse import StructureCache

    cache = StructureCache()
    nm = x.cache.get("neighbours", x.stride)
    if nm is not None:  # same voxels at this level: the neighbour map stays valid
        cache.set("neighbours", x.stride, nm)
    return SparseVoxelTensor(x.coords, x.feats, x.spatial_shape, x.batch_size, x.stride, cache)


def _zero_(module: nn.Module) -> None:
    if any(p.device.type == "meta" for p in module.parameters()):
        return
    with torch.no_grad():
        for p in module.parameters():
            p.zero_()


def _basic_init(module: nn.Module) -> None:
    """Official init: every nn.Linear xavier-uniform with zero bias (convs keep their own)."""
    if isinstance(module, nn.Linear) and module.weight.device.type != "meta":
        nn.init.xavier_uniform_(module.weight)
        if module.bias is not None:
            nn.init.zeros_(module.bias)


def _block_kwargs(args: Mapping[str, Any]) -> dict[str, Any]:
    return {k: args[k] for k in ("use_checkpoint", "mlp_ratio") if k in args}


# -- encoder / decoder ------------------------------------------------------------------------


@dataclass
class EncoderOutput:
    """z / mean / logvar: (L, latent) at stride 2^(stages-1), sharing the encoder's cache."""

    z: SparseVoxelTensor
    mean: torch.Tensor
    logvar: torch.Tensor


@dataclass
class DecoderOutput:
    """Decoder result at full resolution (stride 1).

    voxels: the decoded tensor (coords (N, 4) [b, x, y, z]; feats = raw (N, 7) output).
    f0: (N, C_last) fp32, the final layer norm output (FunArt's surface features).
    vertices: (N, 3) dual vertex in voxel-local units, (1 + 2m) sigmoid - m.
    flag_logits: (N, 3); split_weight: (N, 1) softplus.
    subdiv_logits: per C2S block (coarse to fine), (Nc_i, 8) fp32 logits.
    subdiv_target: per C2S block, (Nc_i, 8) bool ground truth when the encoder's structure
        was reused (else None).
    structure_reused: True when every C2S step reused the encoder's structure.
    """

    voxels: SparseVoxelTensor
    f0: torch.Tensor
    vertices: torch.Tensor
    flag_logits: torch.Tensor
    split_weight: torch.Tensor
    subdiv_logits: list[torch.Tensor] = field(default_factory=list)
    subdiv_target: list[torch.Tensor | None] = field(default_factory=list)
    structure_reused: bool = True


class _SCVAEBase(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.compute_dtype = torch.float32

    def set_compute_dtype(self, dtype: torch.dtype) -> "_SCVAEBase":
        """Cast the trunk (``blocks``) to ``dtype``; layer norms and the in/out linears stay fp32
        (as the official fp16 models)."""
        if dtype not in (torch.float32, torch.bfloat16, torch.float16):
            raise ConfigError(f"SC-VAE dtype must be float32, bfloat16 or float16, got {dtype}")
        for m in self.blocks.modules():
            if isinstance(m, LayerNorm32):
                m.float()
            elif isinstance(m, (nn.Linear, SubMConv3d)):
                m.to(dtype)
        self.compute_dtype = dtype
        return self

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    @staticmethod
    def _stages(config: EncoderConfig | DecoderConfig, transition: type[nn.Module]) -> nn.ModuleList:
        """The trunk: per stage ``num_blocks[i]`` ConvNeXt blocks at ``model_channels[i]``, then
        (all but the last stage) ``transition`` to the next stage's channels (the encoder
        downsamples, the decoder upsamples; the official models' module layout)."""
        ch = config.model_channels
        blocks = nn.ModuleList()
        for i, n in enumerate(config.num_blocks):
            kw = _block_kwargs(config.block_args[i])
            stage = nn.ModuleList([SparseConvNeXtBlock3d(ch[i], **kw) for _ in range(n)])
            if i < len(ch) - 1:
                stage.append(transition(ch[i], ch[i + 1], **kw))
            blocks.append(stage)
        return blocks


class FlexiDualGridVaeEncoder(_SCVAEBase):
    """O-Voxel (dual vertices + flags) -> latent tokens at stride 2^(stages-1)."""

    def __init__(self, config: EncoderConfig):
        super().__init__()
        self.config = config
        ch = config.model_channels
        self.input_layer = nn.Linear(ENCODER_IN_CHANNELS, ch[0])
        self.to_latent = nn.Linear(ch[-1], 2 * config.latent_channels)
        self.blocks = self._stages(config, SparseResBlockS2C3d)
        self.apply(_basic_init)

    @staticmethod
    def input_features(vertices: torch.Tensor, flags: torch.Tensor) -> torch.Tensor:
        """(N, 6) fp32 [v - 0.5, flags - 0.5] from (N, 3) vertices in [0, 1] and (N, 3) flags."""
        return torch.cat([vertices.float() - 0.5, flags.float() - 0.5], 1)

    def forward(self, x: SparseVoxelTensor, sample_posterior: bool = False, generator=None) -> EncoderOutput:
        """x: (N, 6) input features at stride 1 (see :meth:`input_features`)."""
        if x.channels != ENCODER_IN_CHANNELS:
            raise ModelError(f"SC-VAE encoder: input must have {ENCODER_IN_CHANNELS} channels, got {x.channels}")
        h = x.replace(self.input_layer(x.feats.float()).to(self.compute_dtype))
        for stage in self.blocks:
            for block in stage:
                h = block(h)
        feats = F.layer_norm(h.feats.float(), h.feats.shape[-1:])
        out = self.to_latent(feats)
        mean, logvar = out.chunk(2, dim=-1)
        z = mean
        if sample_posterior:
            noise = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
            z = mean + torch.exp(0.5 * logvar) * noise
        return EncoderOutput(z=h.replace(z), mean=mean, logvar=logvar)


class FlexiDualGridVaeDecoder(_SCVAEBase):
    """Latent tokens -> O-Voxel prediction + F0 at full resolution."""

    def __init__(self, config: DecoderConfig):
        super().__init__()
        self.config = config
        ch = config.model_channels
        self.from_latent = nn.Linear(config.latent_channels, ch[0])
        self.output_layer = nn.Linear(ch[-1], DECODER_OUT_CHANNELS)
        self.blocks = self._stages(config, SparseResBlockC2S3d)
        self.apply(_basic_init)

    def forward(
        self, z: SparseVoxelTensor, reuse_structure: bool = True, max_voxels: int | None = 20_000_000
    ) -> DecoderOutput:
        """z: (L, latent) tokens. ``reuse_structure``: follow the encoder's cached structure when
        present (F0 aligned with the encoder's input); else predict it from ``to_subdiv``."""
        h = z.replace(self.from_latent(z.feats.float()).to(self.compute_dtype))
        logits: list[torch.Tensor] = []
        targets: list[torch.Tensor | None] = []
        reused = True
        for stage in self.blocks:
            for block in stage:
                if isinstance(block, SparseResBlockC2S3d):
                    target = h.cache.get("subdivision", h.stride) if reuse_structure else None
                    if target is not None and target.shape[0] != h.num_voxels:
                        target = None
                    cache_before = h.cache
                    h, sub = block(h, reuse_structure=reuse_structure, max_voxels=max_voxels)
                    reused = reused and reuse_structure and h.cache is cache_before
                    logits.append(sub)
                    targets.append(target)
                else:
                    h = block(h)
        f0 = F.layer_norm(h.feats.float(), h.feats.shape[-1:])
        raw = self.output_layer(f0)
        m = self.config.voxel_margin
        vertices = (1.0 + 2.0 * m) * torch.sigmoid(raw[:, 0:3]) - m
        return DecoderOutput(
            voxels=h.replace(raw),
            f0=f0,
            vertices=vertices,
            flag_logits=raw[:, 3:6],
            split_weight=F.softplus(raw[:, 6:7]),
            subdiv_logits=logits,
            subdiv_target=targets,
            structure_reused=reused,
        )


def build_encoder(config: EncoderConfig, device: str | torch.device | None = None) -> FlexiDualGridVaeEncoder:
    """Build an encoder (``device="meta"`` allocates no weights)."""
    with torch.device(device or "cpu"):
        return FlexiDualGridVaeEncoder(config)


def build_decoder(config: DecoderConfig, device: str | torch.device | None = None) -> FlexiDualGridVaeDecoder:
    with torch.device(device or "cpu"):
        return FlexiDualGridVaeDecoder(config)


def kl_divergence(mean: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """Mean over tokens of KL(N(mean, exp(logvar)) || N(0, 1)) summed over channels."""
    return 0.5 * torch.mean(torch.sum(mean.square() + logvar.exp() - 1.0 - logvar, dim=-1))
