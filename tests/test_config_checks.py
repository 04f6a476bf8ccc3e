"""The shared config checks: one wording per constraint, the field named as Class.field."""

from __future__ import annotations

import math

import pytest

from funart.capture import CaptureConfig, DepthNoiseConfig, ShadingConfig, TrajectoryConfig
from funart.errors import ConfigError
from funart.mapping import GeometricSegmenterConfig
from funart.ovoxel import MeshToOVoxelConfig, TSDFToOVoxelConfig


@pytest.mark.parametrize("make, message", [
    (lambda: DepthNoiseConfig(sigma_base_m=-0.001), r"DepthNoiseConfig\.sigma_base_m: expected a finite value >= 0, got -0\.001"),
    (lambda: TrajectoryConfig(wall_clearance_m=math.nan), r"TrajectoryConfig\.wall_clearance_m: expected a finite value >= 0, got nan"),
    (lambda: ShadingConfig(sun=math.inf), r"ShadingConfig\.sun: expected a finite value >= 0, got inf"),
    (lambda: GeometricSegmenterConfig(behind_margin_m=-1.0), r"GeometricSegmenterConfig\.behind_margin_m: expected a finite value >= 0"),
    (lambda: GeometricSegmenterConfig(max_planes=0), r"GeometricSegmenterConfig\.max_planes: expected a positive integer, got 0"),
    (lambda: CaptureConfig(frames=True), r"CaptureConfig\.frames: expected a positive integer, got true"),
    (lambda: CaptureConfig(seed=-1), r"CaptureConfig\.seed: expected an integer >= 0, got -1"),
    (lambda: MeshToOVoxelConfig(resolution=1), r"MeshToOVoxelConfig\.resolution: expected an integer >= 2, got 1"),
    (lambda: MeshToOVoxelConfig(chunk=999), r"MeshToOVoxelConfig\.chunk: expected an integer >= 1000, got 999"),
    (lambda: TSDFToOVoxelConfig(sample_chunk=2.5), r"TSDFToOVoxelConfig\.sample_chunk: expected a positive integer, got 2\.5"),
    (lambda: TSDFToOVoxelConfig(grow_m=-0.01), r"TSDFToOVoxelConfig\.grow_m: expected a finite value >= 0"),
])
def test_bad_values_are_named_with_what_was_expected(make, message):
    with pytest.raises(ConfigError, match=message):
        make()


def test_defaults_and_the_bounds_themselves_are_accepted():
    """Constructing raises on a bad value; these are all at or inside the bounds."""
    DepthNoiseConfig(sigma_base_m=0.0), TrajectoryConfig(), ShadingConfig(), GeometricSegmenterConfig(max_planes=1)
    CaptureConfig(seed=0, frames=1), MeshToOVoxelConfig(resolution=2, chunk=1000)
    TSDFToOVoxelConfig(neighbourhood_cells=0, max_grow_steps=0, grow_m=0.0, sample_chunk=1)
