"""The native (CPU-trained) SC-VAE architectures: widths and depths of the TRELLIS.2 family.

Every preset builds the official classes (:mod:`funart.backbone.scvae`) with the official module
names, so a native checkpoint loads through the same strict loader as an official one. The
networks are fully convolutional: a preset trained at one resolution runs at any multiple of its
downsampling factor.

- ``v1`` (``assets/native_scvae``): 5 levels (16x compression), channels 32..128, F0 32 channels,
  one ConvNeXt block per level. At R = 64 its Z is a 4^3 grid.
- ``v2``: 4 levels (8x compression: Z on a 16^3 grid at R = 128, 8^3 at R = 64), F0 at the
  official 64 channels. Width goes where it is cheap: a full-resolution voxel costs the final
  channel-to-space block's two convolutions (level-1 32 -> 8 x 64 children, then 64 -> 64 at full
  resolution, the official structure) and nothing else, while the coarse levels (1/5, 1/20, 1/100
  of the voxels) carry 64-128 channels and most of the blocks. The encoder's first
  space-to-channel step keeps 8 channels per child (the input has 6 numbers per voxel), so the
  first downsampling is not a bottleneck.
"""

from __future__ import annotations

from dataclasses import dataclass

from funart.backbone.scvae_config import DecoderConfig, EncoderConfig
from funart.errors import ConfigError, listed


@dataclass(frozen=True)
class NativeArchitecture:
    """Widths and depths of a native SC-VAE (one entry per level, finest first for the encoder,
    coarsest first for the decoder, as in the official configs)."""

    encoder_channels: tuple[int, ...] = (32, 32, 64, 64, 128)
    encoder_blocks: tuple[int, ...] = (0, 1, 1, 1, 1)
    decoder_channels: tuple[int, ...] = (128, 64, 64, 32, 32)
    decoder_blocks: tuple[int, ...] = (1, 1, 1, 1, 0)
    latent_channels: int = 32

    def __post_init__(self) -> None:
        if len(self.encoder_channels) != len(self.decoder_channels):
            raise ConfigError(
                f"NativeArchitecture: encoder has {len(self.encoder_channels)} levels, decoder {len(self.decoder_channels)}"
            )

    @property
    def downsample(self) -> int:
        return 2 ** (len(self.encoder_channels) - 1)

    @property
    def f0_channels(self) -> int:
        return self.decoder_channels[-1]

    def encoder_config(self) -> EncoderConfig:
        return EncoderConfig.convnext(self.encoder_channels, self.encoder_blocks, self.latent_channels)

    def decoder_config(self, resolution: int) -> DecoderConfig:
        return DecoderConfig.convnext(resolution, self.decoder_channels, self.decoder_blocks, self.latent_channels)


ARCHITECTURES: dict[str, NativeArchitecture] = {
    "v1": NativeArchitecture(),
    "v2": NativeArchitecture(
        encoder_channels=(64, 64, 128, 128),
        encoder_blocks=(0, 1, 1, 2),
        decoder_channels=(128, 128, 32, 64),
        decoder_blocks=(2, 1, 1, 0),
        latent_channels=32,
    ),
}


def get_architecture(name: str) -> NativeArchitecture:
    if name not in ARCHITECTURES:
        raise ConfigError(f"unknown native SC-VAE architecture {name!r}; available: {listed(sorted(ARCHITECTURES))}")
    return ARCHITECTURES[name]
