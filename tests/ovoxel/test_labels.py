"""Per-voxel GT labels: parts, FIEs, distance gate, world placement."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from _ovoxel_helpers import box_mesh

from funart.errors import InputError
from funart.geometry import make_transform, rotation_about_axis, transform_points
from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel, transfer_labels
from funart.ovoxel.labels import nearest_faces
from funart.procgen import generate_object

CFG = MeshToOVoxelConfig(resolution=64)


def _region_truth(p_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the two-part cabinet's base, door slab and handle are (object frame).

    The base front (y = -0.15) and the door back (y = -0.155) are closer than a voxel: cells
    holding both get a vertex between them (y ~ -0.1525), so that band is left out.
    """
    door = (p_obj[:, 1] < -0.154) & (p_obj[:, 1] > -0.177)
    handle = (p_obj[:, 1] < -0.177) & (np.abs(p_obj[:, 0] - 0.14) < 0.02) & (np.abs(p_obj[:, 2] - 0.25) < 0.065)
    base = p_obj[:, 1] > -0.151
    return base, door, handle


def test_two_part_object_labels(two_part_object):
    obj = two_part_object
    clutter = box_mesh((0.1, 0.1, 0.1), (0.0, 0.6, 0.05))  # unannotated geometry next to the object
    ov = mesh_to_ovoxel(trimesh.util.concatenate([obj.mesh_at(), clutter]), config=CFG)
    labels = transfer_labels(ov, obj, max_distance_m=0.5 * ov.voxel_size_m)
    assert labels.part_names == ("base", "door0") and labels.fie_names == ("door0_handle",)
    p = ov.positions_metric()
    base, door, handle = _region_truth(p)
    far = p[:, 1] > 0.4
    assert np.all(labels.part[far] == -1) and np.all(labels.fie[far] == -1)
    assert np.mean(labels.part[base & ~far] == 0) > 0.98
    assert np.mean(labels.part[door] == 1) > 0.95
    assert np.all(labels.part[handle] == 1)
    assert np.mean(labels.fie[handle] == 0) > 0.95
    assert np.all(labels.fie[labels.part == 0] == -1)
    # masks for Grounding(mask_domain="ovoxel")
    np.testing.assert_array_equal(labels.fie_mask("door0_handle"), np.nonzero(labels.fie == 0)[0])
    np.testing.assert_array_equal(labels.part_mask("base"), np.nonzero(labels.part == 0)[0])
    with pytest.raises(KeyError, match="Available"):
        labels.part_mask("lid")
    assert np.all(labels.distance_m[labels.part >= 0] <= 0.5 * ov.voxel_size_m)


def test_world_frame_ovoxel_needs_the_placement(two_part_object):
    obj = two_part_object
    T_world_obj = make_transform(rotation_about_axis([0, 0, 1], 0.7), [2.0, 1.0, 0.0])
    world_mesh = obj.mesh_at().apply_transform(T_world_obj)
    ov = mesh_to_ovoxel(world_mesh, config=CFG)  # canonical fitted in the world frame
    gate = 0.5 * ov.voxel_size_m
    labels = transfer_labels(ov, obj, gate, T_frame_obj=T_world_obj)
    p_obj = transform_points(np.linalg.inv(T_world_obj), ov.positions_metric())
    base, door, handle = _region_truth(p_obj)
    assert np.mean(labels.part[base] == 0) > 0.98
    assert np.mean(labels.part[door] == 1) > 0.95
    assert np.mean(labels.fie[handle] == 0) > 0.95
    unplaced = transfer_labels(ov, obj, gate)
    assert np.all(unplaced.part == -1)


def test_procedural_object_every_part_and_fie_gets_cells():
    obj = generate_object("base_cabinet", 0)
    ov = mesh_to_ovoxel(obj.mesh_at(), config=CFG)
    labels = transfer_labels(ov, obj, max_distance_m=ov.voxel_size_m)
    assert np.mean(labels.part >= 0) > 0.99
    for i in range(len(labels.part_names)):
        assert np.sum(labels.part == i) > 20
    for i in range(len(labels.fie_names)):
        assert np.sum(labels.fie == i) > 3


def test_nearest_faces_exact_distance():
    tris = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 0, 1], [0, 1, 1]]], dtype=float)
    q = np.array([[0.2, 0.2, 0.3], [0.2, 0.2, 0.8], [2.0, 0.0, 0.0]])
    d, f = nearest_faces(q, tris, spacing=0.1)
    np.testing.assert_allclose(d, [0.3, 0.2, 1.0])
    np.testing.assert_array_equal(f, [0, 1, 0])


def test_bad_gate(two_part_object):
    ov = mesh_to_ovoxel(two_part_object.mesh_at(), config=MeshToOVoxelConfig(resolution=16))
    with pytest.raises(InputError, match="max_distance_m"):
        transfer_labels(ov, two_part_object, 0.0)
    with pytest.raises(InputError, match="rigid"):
        transfer_labels(ov, two_part_object, 0.01, T_frame_obj=np.eye(4) * 2)
