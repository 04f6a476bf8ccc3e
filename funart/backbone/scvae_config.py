"""Configs of the TRELLIS.2 shape SC-VAE (the ``args`` of the official JSON files), validated.

``EncoderConfig`` / ``DecoderConfig`` carry the official field names, so an official
``{"name": ..., "args": {...}}`` JSON parses without renaming; ``official_*_config`` are the
released ``shape_{enc,dec}_next_dc_f16c32_fp16`` architectures. The networks that these configs
build live in :mod:`funart.backbone.scvae`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import MISSING, dataclass
from typing import Any

from funart.errors import ConfigError, listed, shown

ENCODER_NAME = "FlexiDualGridVaeEncoder"
DECODER_NAME = "FlexiDualGridVaeDecoder"
ENCODER_IN_CHANNELS = 6  # [v - 0.5 (3), flags - 0.5 (3)]
DECODER_OUT_CHANNELS = 7  # [vertex logits (3), flag logits (3), split weight (1)]

BLOCK_TYPES = ("SparseConvNeXtBlock3d",)
DOWN_BLOCK_TYPES = ("SparseResBlockS2C3d",)
UP_BLOCK_TYPES = ("SparseResBlockC2S3d",)
_BLOCK_ARG_KEYS = {"use_checkpoint", "mlp_ratio"}


# -- configs ------------------------------------------------------------------------------


def _as_tuple(value: Any, name: str, kind: type) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"SC-VAE config: {name} must be a list, got {type(value).__name__} {shown(value)}")
    try:
        return tuple(kind(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"SC-VAE config: {name} must be a list of {kind.__name__}, got {shown(value)}") from exc


def _check_common(
    cfg_name: str,
    model_channels: tuple[int, ...],
    num_blocks: tuple[int, ...],
    block_type: tuple[str, ...],
    resample_type: tuple[str, ...],
    resample_field: str,
    allowed_resample: tuple[str, ...],
    block_args: tuple[Mapping[str, Any], ...],
    latent_channels: int,
    down: bool,
) -> None:
    n = len(model_channels)
    if n < 1:
        raise ConfigError(f"{cfg_name}: model_channels must not be empty")
    for fname, seq, want in (
        ("num_blocks", num_blocks, n),
        ("block_type", block_type, n),
        ("block_args", block_args, n),
        (resample_field, resample_type, n - 1),
    ):
        if len(seq) != want:
            raise ConfigError(
                f"{cfg_name}: {fname} has {len(seq)} entries, expected {want} for model_channels [{listed(model_channels)}]"
            )
    if any(c <= 0 for c in model_channels) or latent_channels <= 0:
        raise ConfigError(f"{cfg_name}: channels must be positive, got [{listed(model_channels)}] / {latent_channels}")
    if any(b < 0 for b in num_blocks):
        raise ConfigError(f"{cfg_name}: num_blocks must be >= 0, got [{listed(num_blocks)}]")
    for t in block_type:
        if t not in BLOCK_TYPES:
            raise ConfigError(f"{cfg_name}: block_type {t!r} is not supported; expected one of {listed(BLOCK_TYPES)}")
    for t in resample_type:
        if t not in allowed_resample:
            raise ConfigError(
                f"{cfg_name}: {resample_field} {t!r} is not supported; expected one of {listed(allowed_resample)}"
            )
    for i, args in enumerate(block_args):
        if not isinstance(args, Mapping):
            raise ConfigError(f"{cfg_name}: block_args[{i}] must be an object, got {args!r}")
        unknown = set(args) - _BLOCK_ARG_KEYS
        if unknown:
            raise ConfigError(
                f"{cfg_name}: block_args[{i}] has unknown keys {listed(sorted(unknown))}; expected a subset of {listed(sorted(_BLOCK_ARG_KEYS))}"
            )
    # Channel arithmetic of the resampling blocks.
    for i in range(n - 1):
        c, c_next = model_channels[i], model_channels[i + 1]
        if down:  # S2C: conv1 C -> C_next/8; skip reshapes 8C into (C_next, 8C/C_next)
            if c_next % 8 or (8 * c) % c_next:
                raise ConfigError(
                    f"{cfg_name}: stage {i}->{i + 1} space-to-channel needs {c_next} divisible by 8 and "
                    f"8*{c} divisible by {c_next}"
                )
        else:  # C2S: conv1 C -> 8*C_next; skip repeats C/8 channels C_next/(C/8) times
            if c % 8 or c_next % (c // 8):
                raise ConfigError(
                    f"{cfg_name}: stage {i}->{i + 1} channel-to-space needs {c} divisible by 8 and "
                    f"{c_next} divisible by {c}/8"
                )


@dataclass(frozen=True)
class EncoderConfig:
    """Args of the official ``FlexiDualGridVaeEncoder`` JSON (same field names)."""

    model_channels: tuple[int, ...]
    latent_channels: int
    num_blocks: tuple[int, ...]
    block_type: tuple[str, ...]
    down_block_type: tuple[str, ...]
    block_args: tuple[Mapping[str, Any], ...]
    use_fp16: bool = False

    def __post_init__(self) -> None:
        _check_common(
            "FlexiDualGridVaeEncoder config", self.model_channels, self.num_blocks, self.block_type,
            self.down_block_type, "down_block_type", DOWN_BLOCK_TYPES, self.block_args, self.latent_channels, True,
        )

    @property
    def downsample_factor(self) -> int:
        return 2 ** (len(self.model_channels) - 1)

    @classmethod
    def convnext(cls, channels: Sequence[int], blocks: Sequence[int], latent_channels: int, use_fp16: bool = False) -> "EncoderConfig":
        """The TRELLIS.2 layout: ConvNeXt stages joined by S2C down blocks, no checkpointing."""
        stages = _convnext_stages(channels, blocks, "down_block_type", "SparseResBlockS2C3d")
        return cls(latent_channels=latent_channels, use_fp16=use_fp16, **stages)

    @classmethod
    def from_args(cls, args: Mapping[str, Any]) -> "EncoderConfig":
        """From the official JSON ``args`` object; unknown or missing keys are errors."""
        return cls(**_parse_args(args, cls, "FlexiDualGridVaeEncoder", "down_block_type"))

    def to_args(self) -> dict[str, Any]:
        return _to_args(self)


@dataclass(frozen=True)
class DecoderConfig:
    """Args of the official ``FlexiDualGridVaeDecoder`` JSON (same field names).

    ``resolution`` is the full-resolution grid size R (used for mesh extraction only)."""

    resolution: int
    model_channels: tuple[int, ...]
    latent_channels: int
    num_blocks: tuple[int, ...]
    block_type: tuple[str, ...]
    up_block_type: tuple[str, ...]
    block_args: tuple[Mapping[str, Any], ...]
    voxel_margin: float = 0.5
    use_fp16: bool = False

    def __post_init__(self) -> None:
        _check_common(
            "FlexiDualGridVaeDecoder config", self.model_channels, self.num_blocks, self.block_type,
            self.up_block_type, "up_block_type", UP_BLOCK_TYPES, self.block_args, self.latent_channels, False,
        )
        if self.resolution <= 0:
            raise ConfigError(f"FlexiDualGridVaeDecoder config: resolution must be positive, got {self.resolution}")
        if not (0.0 <= self.voxel_margin <= 1.0):
            raise ConfigError(f"FlexiDualGridVaeDecoder config: voxel_margin must be in [0, 1], got {self.voxel_margin}")

    @property
    def upsample_factor(self) -> int:
        return 2 ** (len(self.model_channels) - 1)

    @classmethod
    def convnext(
        cls, resolution: int, channels: Sequence[int], blocks: Sequence[int], latent_channels: int, use_fp16: bool = False
    ) -> "DecoderConfig":
        """The TRELLIS.2 layout: ConvNeXt stages joined by C2S up blocks, no checkpointing."""
        stages = _convnext_stages(channels, blocks, "up_block_type", "SparseResBlockC2S3d")
        return cls(resolution=resolution, latent_channels=latent_channels, use_fp16=use_fp16, **stages)

    @classmethod
    def from_args(cls, args: Mapping[str, Any]) -> "DecoderConfig":
        return cls(**_parse_args(args, cls, "FlexiDualGridVaeDecoder", "up_block_type"))

    def to_args(self) -> dict[str, Any]:
        return _to_args(self)


def _parse_args(args: Mapping[str, Any], cls: type, name: str, resample_field: str) -> dict[str, Any]:
    if not isinstance(args, Mapping):
        raise ConfigError(f"{name} config: args must be an object, got {type(args).__name__}")
    fields = cls.__dataclass_fields__
    unknown = set(args) - set(fields)
    if unknown:
        raise ConfigError(f"{name} config: unknown args {listed(sorted(unknown))}; expected a subset of {listed(sorted(fields))}")
    required = [f for f, spec in fields.items() if spec.default is MISSING and spec.default_factory is MISSING]
    missing = [f for f in required if f not in args]
    if missing:
        raise ConfigError(f"{name} config: missing args {listed(missing)}")
    out: dict[str, Any] = {}
    out["model_channels"] = _as_tuple(args["model_channels"], "model_channels", int)
    out["num_blocks"] = _as_tuple(args["num_blocks"], "num_blocks", int)
    out["block_type"] = _as_tuple(args["block_type"], "block_type", str)
    out[resample_field] = _as_tuple(args[resample_field], resample_field, str)
    block_args = args["block_args"]
    if not isinstance(block_args, (list, tuple)):
        raise ConfigError(f"{name} config: block_args must be a list of objects, got {block_args!r}")
    out["block_args"] = tuple(dict(a) if isinstance(a, Mapping) else a for a in block_args)
    try:
        out["latent_channels"] = int(args["latent_channels"])
        if "use_fp16" in args:
            out["use_fp16"] = bool(args["use_fp16"])
        if "resolution" in args:
            out["resolution"] = int(args["resolution"])
        if "voxel_margin" in args:
            out["voxel_margin"] = float(args["voxel_margin"])
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} config: bad scalar arg ({exc})") from exc
    return out


def _to_args(cfg: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in cfg.__dataclass_fields__:
        v = getattr(cfg, f)
        if f == "block_args":
            v = [dict(a) for a in v]
        elif isinstance(v, tuple):
            v = list(v)
        out[f] = v
    return out



def _stage_args(n: int, use_checkpoint: bool = False) -> tuple[dict[str, Any], ...]:
    return tuple({"use_checkpoint": use_checkpoint} for _ in range(n))


def _convnext_stages(channels: Sequence[int], blocks: Sequence[int], join_field: str, join_type: str) -> dict[str, Any]:
    """The stage fields of a config: ConvNeXt blocks per stage, ``join_type`` between stages, no checkpointing."""
    n = len(channels)
    return {
        "model_channels": tuple(channels),
        "num_blocks": tuple(blocks),
        "block_type": ("SparseConvNeXtBlock3d",) * n,
        join_field: (join_type,) * (n - 1),
        "block_args": _stage_args(n),
    }


def official_encoder_config() -> EncoderConfig:
    """The released ``shape_enc_next_dc_f16c32_fp16`` architecture (F16, 32 latent channels)."""
    return EncoderConfig.convnext((64, 128, 256, 512, 1024), (0, 4, 8, 16, 4), latent_channels=32, use_fp16=True)


def official_decoder_config(resolution: int = 256) -> DecoderConfig:
    """The released ``shape_dec_next_dc_f16c32_fp16`` architecture."""
    return DecoderConfig.convnext(resolution, (1024, 512, 256, 128, 64), (4, 16, 8, 4, 0), latent_channels=32, use_fp16=True)


def tiny_configs(resolution: int = 32) -> tuple[EncoderConfig, DecoderConfig]:
    """A random-weight-sized SC-VAE pair for smoke runs and ablations: 3 stages (8/16/32 channels),
    Z 4 and F0 8 channels (the model's ``tiny`` preset)."""
    enc = EncoderConfig.convnext((8, 16, 32), (0, 1, 1), latent_channels=4)
    return enc, DecoderConfig.convnext(resolution, (32, 16, 8), (1, 1, 0), latent_channels=4)


def mirrored_decoder_config(enc: EncoderConfig, resolution: int, num_blocks: Sequence[int] | None = None) -> DecoderConfig:
    """A decoder mirroring an encoder's channels (blocks reversed unless given)."""
    ch = tuple(reversed(enc.model_channels))
    nb = tuple(num_blocks) if num_blocks is not None else tuple(reversed(enc.num_blocks))
    return DecoderConfig(
        resolution=resolution,
        model_channels=ch,
        latent_channels=enc.latent_channels,
        num_blocks=nb,
        block_type=("SparseConvNeXtBlock3d",) * len(ch),
        up_block_type=("SparseResBlockC2S3d",) * (len(ch) - 1),
        block_args=tuple(reversed(enc.block_args)),
        use_fp16=enc.use_fp16,
    )
