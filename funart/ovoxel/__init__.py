"""TRELLIS.2 O-Voxel geometry: the format, TSDF -> O-Voxel, mesh -> O-Voxel, O-Voxel -> mesh, GT labels.

Conventions (see :mod:`funart.ovoxel.format`): cells (x, y, z) in [0, R) of the canonical cube,
dual vertices as local offsets in [0, 1], flag a = crossing of the cell's max-corner a-edge,
rows sorted lexicographically by (x, y, z).
"""

from funart.ovoxel.format import (
    RESOLUTION_PRESETS,
    TRELLIS_MARGIN,
    OVoxel,
    dequantize_vertices,
    pack_flags,
    quantize_vertices,
    read_ovoxel,
    unpack_flags,
    write_ovoxel,
)
from funart.ovoxel.from_mesh import MeshToOVoxelConfig, mesh_to_ovoxel
from funart.ovoxel.from_tsdf import TSDFSampler, TSDFToOVoxelConfig, tsdf_to_ovoxel, tsdf_to_ovoxel_with_stats
from funart.ovoxel.labels import VoxelLabels, transfer_labels
from funart.ovoxel.to_mesh import ovoxel_quads, ovoxel_to_mesh, split_quads

__all__ = [
    "RESOLUTION_PRESETS",
    "TRELLIS_MARGIN",
    "MeshToOVoxelConfig",
    "OVoxel",
    "TSDFSampler",
    "TSDFToOVoxelConfig",
    "VoxelLabels",
    "dequantize_vertices",
    "mesh_to_ovoxel",
    "ovoxel_quads",
    "ovoxel_to_mesh",
    "pack_flags",
    "quantize_vertices",
    "read_ovoxel",
    "split_quads",
    "transfer_labels",
    "tsdf_to_ovoxel",
    "tsdf_to_ovoxel_with_stats",
    "unpack_flags",
    "write_ovoxel",
]
