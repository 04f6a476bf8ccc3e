"""Geometry backbone: sparse conv, the TRELLIS.2-compatible shape SC-VAE, checkpoint loading
and frozen O-Voxel features (Z tokens, F0 surface features).

Importing this package imports torch. Public API::

    from funart.backbone import load_backbone, FeatureExtractor, BackboneFeatures
"""

from funart.backbone.conv import SubMConv3d, conv_backend, get_conv_backend, set_conv_backend, submanifold_conv3d
from funart.backbone.features import (
    Backbone,
    BackboneFeatures,
    FeatureCache,
    FeatureExtractor,
    backbone_from_modules,
    load_backbone,
    ovoxel_hash,
)
from funart.backbone.official import find_checkpoints, load_decoder, load_encoder, official_key_report
from funart.backbone.scvae import (
    DecoderConfig,
    DecoderOutput,
    EncoderConfig,
    EncoderOutput,
    FlexiDualGridVaeDecoder,
    FlexiDualGridVaeEncoder,
    build_decoder,
    build_encoder,
    official_decoder_config,
    official_encoder_config,
)
from funart.backbone.sparse import SparseVoxelTensor, StructureCache

__all__ = [
    "Backbone",
    "BackboneFeatures",
    "DecoderConfig",
    "DecoderOutput",
    "EncoderConfig",
    "EncoderOutput",
    "FeatureCache",
    "FeatureExtractor",
    "FlexiDualGridVaeDecoder",
    "FlexiDualGridVaeEncoder",
    "SparseVoxelTensor",
    "StructureCache",
    "SubMConv3d",
    "backbone_from_modules",
    "build_decoder",
    "build_encoder",
    "conv_backend",
    "find_checkpoints",
    "get_conv_backend",
    "load_backbone",
    "load_decoder",
    "load_encoder",
    "official_decoder_config",
    "official_encoder_config",
    "official_key_report",
    "ovoxel_hash",
    "set_conv_backend",
    "submanifold_conv3d",
]
