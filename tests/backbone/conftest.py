"""Tiny SC-VAE configs and analytic O-Voxels shared by the backbone tests."""

from __future__ import annotations

import pytest
import torch

from backbone_fixtures import box_sdf, sdf_ovoxel, sphere_sdf, tiny_decoder_config, tiny_encoder_config, union_sdf


@pytest.fixture
def tiny_configs():
    return tiny_encoder_config(), tiny_decoder_config()


@pytest.fixture(scope="session")
def sphere16():
    return sdf_ovoxel(sphere_sdf(radius=0.3), 16)


@pytest.fixture(scope="session")
def shapes16():
    return [
        sdf_ovoxel(sphere_sdf(radius=0.3), 16),
        sdf_ovoxel(box_sdf(half=(0.35, 0.2, 0.3)), 16),
        sdf_ovoxel(union_sdf(box_sdf(half=(0.4, 0.3, 0.1)), sphere_sdf((0.1, 0.0, 0.2), 0.15)), 16),
    ]


@pytest.fixture(autouse=True)
def _seed_and_one_thread():
    # One intra-op thread: the machine's cores are shared, and the tiny tests are overhead-bound.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def heldout_object():
    """A procedural O-Voxel (R = 64) whose seed lies outside the native backbones' training seeds (>= 2**31)."""
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel
    from funart.procgen import generate_object

    return mesh_to_ovoxel(generate_object("nightstand", 2**31 + 12345).mesh_at(), config=MeshToOVoxelConfig(resolution=64))
