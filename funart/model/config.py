"""Model configuration: one frozen dataclass, presets in one registry, device selection.

Presets are derived from one base with ``dataclasses.replace`` so they differ only where they
say so. ``paper`` is the seed's decoder (about 9.5 M parameters, meant for CUDA); ``cpu`` trains
on a 2-core machine against the native SC-VAE (F0 32 channels); ``tiny`` exists for tests.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

from funart.errors import ConfigError, listed, shown
from funart.scene.objects import FIE_LABELS, PART_LABELS

log = logging.getLogger(__name__)

# Per-query motion class. "functional" = an FIE (handle, knob, button, switch); "none" = no part
# (the Mask2Former no-object class, always the last index).
CLASS_NAMES: tuple[str, ...] = ("rotational", "prismatic", "functional", "none")
ROTATIONAL, PRISMATIC, FUNCTIONAL, NO_PART = range(4)
MOVABLE_CLASSES: tuple[int, ...] = (ROTATIONAL, PRISMATIC)

# Fine semantic vocabulary of the label head: every part label, then every FIE label. The two
# blocks overlap in words ("knob" is both a rotating part and an FIE) but not in meaning, so they
# get separate indices; inference reads only the block of the query's class.
FINE_LABELS: tuple[str, ...] = tuple(f"part:{name}" for name in PART_LABELS) + tuple(f"fie:{name}" for name in FIE_LABELS)
PART_LABEL_OFFSET = 0
FIE_LABEL_OFFSET = len(PART_LABELS)


def fine_label_index(is_fie: bool, label: str) -> int:
    """Index of ``label`` in FINE_LABELS; unknown part labels map to ``other``, unknown FIE labels to -1."""
    if is_fie:
        return FIE_LABEL_OFFSET + FIE_LABELS.index(label) if label in FIE_LABELS else -1
    return PART_LABEL_OFFSET + PART_LABELS.index(label if label in PART_LABELS else "other")


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the part decoder. Token counts are per object; widths are channels."""

    name: str
    num_surface_tokens: int
    """N: surface (F0) tokens kept per object by farthest-point sampling."""
    num_latent_tokens: int
    """L: latent (Z) tokens kept per object by farthest-point sampling."""
    d_model: int
    """d: shared width of tokens and queries."""
    num_heads: int
    ffn_dim: int
    """hidden width of every Transformer feed-forward block."""
    num_encoder_layers: int
    num_decoder_layers: int
    num_queries: int
    """K: learned part queries."""
    f0_dim: int = 64
    """C_f: channels of the SC-VAE decoder's full-resolution features F0."""
    z_dim: int = 32
    """C_z: channels of the SC-VAE latent Z."""
    num_pos_freqs: int = 8
    """sinusoidal frequencies per coordinate: pi * 2^k, k < num_pos_freqs."""
    dropout: float = 0.0
    """dropout on the attention outputs and in the FFNs, not on attention weights: on CPU a
    dropout on the N x N attention probabilities pushes SDPA off its fused kernel and made a
    training step of the cpu preset 2.5x slower (0.45 -> 1.2 s, measured here)."""
    use_latent_tokens: bool = True
    """False: the decoder attends to the surface (F0) tokens only (the F0-only ablation)."""
    origin_mode: str = "centroid_offset"
    """"centroid_offset" (soft-mask centroid + regressed offset) or "absolute" (the origin head
    regresses the point directly: the absolute-origin ablation)."""
    position_in_tokens: bool = False
    """True: each token's content is its projected features plus its position embedding (as in
    ViT), so the per-token mask features know where a token is. False (the seed's DETR style, and
    every shipped checkpoint): positions enter only the attention queries and keys, so tokens
    whose features are identical get identical mask logits. Off by default: in the 48-object
    fitting probe (``benchmarks/fit_speed.py``, RESULTS.md) it learned masks no faster."""
    local_context_layers: int = 0
    """EdgeConv layers (``funart.model.layers.LocalContext``) over each surface token's
    ``local_context_k`` nearest tokens before the encoder; 0 = none (every shipped checkpoint).
    Off by default: in the 48-object fitting probe (``benchmarks/fit_speed.py``, RESULTS.md) two
    layers on top of ``position_in_tokens`` raised the rotational-part mask IoU only from 0.25 to
    0.32 and doubled the step time."""
    local_context_k: int = 16
    num_classes: int = len(CLASS_NAMES)
    num_fine_labels: int = len(FINE_LABELS)

    def __post_init__(self) -> None:
        for name in (
            "num_surface_tokens",
            "num_latent_tokens",
            "d_model",
            "num_heads",
            "ffn_dim",
            "num_queries",
            "f0_dim",
            "z_dim",
            "num_pos_freqs",
            "num_decoder_layers",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"ModelConfig[{self.name}].{name}: expected a positive integer, got {shown(value)}")
        if self.local_context_k is True or not isinstance(self.local_context_k, int) or self.local_context_k < 1:
            raise ConfigError(f"ModelConfig[{self.name}].local_context_k: expected a positive integer, got {self.local_context_k!r}")
        for name in ("num_encoder_layers", "local_context_layers"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"ModelConfig[{self.name}].{name}: expected an integer >= 0, got {shown(value)}")
        for name in ("use_latent_tokens", "position_in_tokens"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"ModelConfig[{self.name}].{name}: expected true or false, got {getattr(self, name)!r}")
        if self.d_model % self.num_heads:
            raise ConfigError(f"ModelConfig[{self.name}]: d_model {self.d_model} is not divisible by num_heads {self.num_heads}")
        if self.origin_mode not in ("centroid_offset", "absolute"):
            raise ConfigError(f"ModelConfig[{self.name}].origin_mode: {self.origin_mode!r}, expected 'centroid_offset' or 'absolute'")
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"ModelConfig[{self.name}].dropout: expected 0 <= dropout < 1, got {self.dropout!r}")
        if self.num_classes != len(CLASS_NAMES):
            raise ConfigError(f"ModelConfig[{self.name}].num_classes: expected {len(CLASS_NAMES)} ({CLASS_NAMES}), got {self.num_classes}")
        if self.num_fine_labels != len(FINE_LABELS):
            raise ConfigError(
                f"ModelConfig[{self.name}].num_fine_labels: expected {len(FINE_LABELS)} (the vocabulary of this FunArt), got {self.num_fine_labels}"
            )

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "ModelConfig":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"ModelConfig: unknown fields {listed(unknown)} (known: {listed(sorted(known))})")
        try:
            return cls(**data)
        except TypeError as exc:
            raise ConfigError(f"ModelConfig: {exc}") from None


_PAPER = ModelConfig(
    name="paper",
    num_surface_tokens=4096,
    num_latent_tokens=256,
    d_model=256,
    num_heads=8,
    ffn_dim=1024,
    num_encoder_layers=6,
    num_decoder_layers=4,
    num_queries=32,
)

TRAINING_ONLY_FIELDS = ("dropout",)
"""ModelConfig fields that change training only, not the network a checkpoint loads into: a
checkpoint trained with dropout loads where its preset without dropout is requested."""

PRESETS: dict[str, ModelConfig] = {
    "paper": _PAPER,
    "cpu": dataclasses.replace(
        _PAPER,
        name="cpu",
        # Sized for training on 2 CPU cores: d = 128, 2 encoder layers and N = 1024 make a step of
        # batch 4 ~6x cheaper than d = 192 / 3 layers / N = 2048 (0.36 vs 2.3 s, one thread), and
        # that 6x in steps is what made the masks learnable in the time a CPU run has (the larger
        # model had not learned masks after 550 steps; see assets/predictor/MODEL_CARD.md). The
        # price is small-FIE coverage: at R = 64, FPS over N = 1024 leaves 38 % of FIEs >= 3 tokens
        # (52 % at 2048; the card's coverage table).
        num_surface_tokens=1024,
        num_latent_tokens=64,
        d_model=128,
        num_heads=4,
        ffn_dim=512,
        num_encoder_layers=2,
        num_decoder_layers=3,
        num_queries=24,
        f0_dim=32,  # the native SC-VAE's F0 width (assets/native_scvae, decoder channels ... 32)
    ),
    "tiny": dataclasses.replace(
        _PAPER,
        name="tiny",
        num_surface_tokens=64,
        num_latent_tokens=16,
        d_model=32,
        num_heads=2,
        ffn_dim=64,
        num_encoder_layers=1,
        num_decoder_layers=2,
        num_queries=6,
        f0_dim=8,
        z_dim=4,
        num_pos_freqs=4,
    ),
}


def get_preset(name: str, **overrides) -> ModelConfig:
    """The preset ``name``, optionally with fields replaced (``get_preset("cpu", num_queries=16)``)."""
    if name not in PRESETS:
        raise ConfigError(f"unknown model preset {name!r}; available presets: {listed(sorted(PRESETS))}")
    cfg = PRESETS[name]
    return dataclasses.replace(cfg, **overrides) if overrides else cfg


def resolve_device(device: str = "auto"):
    """A torch.device: ``auto`` picks CUDA when available, else CPU; ``cpu``/``cuda[:i]`` force one."""
    import torch

    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ConfigError(f"device: {device!r} is not a device (expected auto, cpu, cuda or cuda:N): {exc}") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device: {device!r} requested but CUDA is not available on this machine (use --device cpu or auto)")
    if dev.type not in ("cpu", "cuda"):
        raise ConfigError(f"device: {device!r} is not supported (expected auto, cpu, cuda or cuda:N)")
    return dev
