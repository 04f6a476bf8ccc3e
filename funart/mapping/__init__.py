"""Instance-labelled TSDF mapping: integration, segmentation, object extraction, persistence.

The O-Voxel converter relies on ``InstanceTSDF.voxel_size_m``, ``.truncation_m``, ``.sample``,
``.instance_ids`` and ``.surface_points``, and on ``save_map`` / ``load_map``.

Pipeline: ``build_map(sequence, segmenter, TSDFConfig(...))`` integrates every frame (labels
fused by voting when the segmenter gives 2D masks), lets the segmenter relabel in 3D, and
annotates instances (frames seen, GT object when the capture knew it); ``extract_objects(map)``
gives one ``ExtractedObject`` per instance with its canonical frame tau(x) = s (x - t).
Voxel (i, j, k) has its centre at world (i, j, k) x voxel_size_m.
"""

from funart.mapping.build import BuildStats, annotate_instances, build_map
from funart.mapping.io import load_map, save_map
from funart.mapping.objects import ExtractedObject, extract_objects
from funart.mapping.segment import (
    GeometricSegmenter,
    GeometricSegmenterConfig,
    InstanceSegmenter,
    MaskSegmenter,
    make_segmenter,
)
from funart.mapping.surface import SurfaceConfig, SurfaceCrossings
from funart.mapping.tsdf import InstanceMeta, InstanceTSDF, TSDFConfig

__all__ = [
    "BuildStats",
    "ExtractedObject",
    "GeometricSegmenter",
    "GeometricSegmenterConfig",
    "InstanceMeta",
    "InstanceSegmenter",
    "InstanceTSDF",
    "MaskSegmenter",
    "SurfaceConfig",
    "SurfaceCrossings",
    "TSDFConfig",
    "annotate_instances",
    "build_map",
    "extract_objects",
    "load_map",
    "make_segmenter",
    "save_map",
]
