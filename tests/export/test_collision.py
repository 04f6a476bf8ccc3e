"""CoACD decomposition: tight hulls, cache, fallbacks on timeout/crash, degenerate hulls, voxels."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import trimesh

from funart.errors import ExportError, SceneFormatError
from funart.export import collision as col
from funart.export.collision import FAST_CONFIG, CollisionConfig, clean_hull, decompose_mesh, decompose_scene, fallback_pieces
from funart.export.fixtures import box, demo_cabinet
from funart.export.voxels import ObjectVoxels, boxes_from_voxels, mesh_from_voxels
from funart.scene import Grounding, Joint, Part, single_object_scene
from funart.scene.objects import ArticulatedObject


def _inside_any(hulls, point) -> bool:
    return any(h.contains([point])[0] for h in hulls)


def test_default_hulls_are_convex_tight_and_keep_cavities(cabinet_scene, cabinet_collision):
    obj = cabinet_scene.objects[0]
    for (o, body), result in cabinet_collision.items():
        assert result.method == "coacd", (body, result.warnings)
        assert result.hulls, body
        for h in result.hulls:
            assert h.is_watertight and h.is_convex and h.volume > 0
        mesh = obj.base_mesh if body == "base" else obj.part(body).mesh
        assert result.volume / mesh.volume < 1.05, (body, result.volume / mesh.volume)
    # the open compartments, the drawer's interior and the handle gap stay empty
    assert not _inside_any(cabinet_collision.hulls("cab", "base"), (0.0, 0.0, 0.3))
    assert not _inside_any(cabinet_collision.hulls("cab", "base"), (0.0, 0.0, 0.7))
    assert not _inside_any(cabinet_collision.hulls("cab", "drawer"), (0.0, 0.0, 0.7))
    handle_gap = (0.23, -0.28, 0.33)  # between the bar (y -0.305..-0.29) and the slab (y > -0.27)
    assert not _inside_any(cabinet_collision.hulls("cab", "door"), handle_gap)
    assert _inside_any(cabinet_collision.hulls("cab", "door"), (0.23, -0.2975, 0.33))  # the bar itself


def test_cache_hit_returns_the_same_hulls(tmp_path):
    mesh = demo_cabinet().part("door").mesh
    first = decompose_mesh(mesh, FAST_CONFIG, cache_dir=tmp_path)
    assert not first.cached and len(list(tmp_path.glob("*.npz"))) == 1
    second = decompose_mesh(mesh, FAST_CONFIG, cache_dir=tmp_path)
    assert second.cached and second.method == first.method
    assert [len(h.vertices) for h in second.hulls] == [len(h.vertices) for h in first.hulls]
    for a, b in zip(first.hulls, second.hulls):
        np.testing.assert_array_equal(a.vertices, b.vertices)
    # the same seed gives the same hulls without the cache, too
    again = decompose_mesh(mesh, FAST_CONFIG)
    for a, b in zip(first.hulls, again.hulls):
        np.testing.assert_array_equal(a.vertices, b.vertices)
    # another config is another key
    decompose_mesh(mesh, CollisionConfig(threshold=0.03, mcts_iterations=30), cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 2


def test_corrupt_cache_entry_is_a_miss(tmp_path):
    mesh = box((0, 0, 0), (0.1, 0.2, 0.3))
    (tmp_path / f"{col.cache_key(mesh, FAST_CONFIG)}.npz").write_bytes(b"not an npz")
    result = decompose_mesh(mesh, FAST_CONFIG, cache_dir=tmp_path)
    assert not result.cached and result.method == "coacd" and len(result.hulls) == 1


def test_timeout_falls_back_with_a_warning_and_is_cached_with_its_timeout(tmp_path):
    carcass = demo_cabinet(with_knob=False).base_mesh
    result = decompose_mesh(carcass, CollisionConfig(timeout_s=0.05), cache_dir=tmp_path)
    assert result.method in ("fallback_voxel", "fallback_hull")
    assert any("timeout" in w for w in result.warnings)
    assert result.coacd_failure == "timeout" and result.coacd_timeout_s == 0.05 and not result.cached
    assert len(list(tmp_path.glob("*.npz"))) == 1  # the rules of reusing it: test_collision_cache.py
    # the fallback keeps the compartments open (a single convex hull would fill them)
    assert result.method == "fallback_voxel"
    assert not _inside_any(result.hulls, (0.0, 0.0, 0.3))


def test_crashing_worker_falls_back(monkeypatch, tmp_path):
    # a worker process that dies of SIGSEGV, as CoACD does on some self-intersecting soups
    crash = "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)"
    monkeypatch.setattr(col, "WORKER_COMMAND", (sys.executable, "-c", crash))
    mesh = box((0, 0, 0), (0.2, 0.2, 0.2))
    result = decompose_mesh(mesh, FAST_CONFIG, cache_dir=tmp_path)
    assert result.method == "fallback_hull" and len(result.hulls) == 1
    assert any("crash" in w and "-11" in w for w in result.warnings)
    assert np.isclose(result.hulls[0].volume, 0.008)


def test_non_watertight_mesh_is_remeshed_with_a_warning():
    closed = box((0, 0, 0), (0.3, 0.2, 0.1))
    # a triangle soup (no shared vertices), as scanned or generated meshes come: not watertight
    soup = trimesh.Trimesh(closed.triangles.reshape(-1, 3), np.arange(36).reshape(-1, 3), process=False)
    assert not soup.is_watertight and FAST_CONFIG.coacd_params(soup)["preprocess_mode"] == "on"
    result = decompose_mesh(soup, FAST_CONFIG)
    assert result.method == "coacd" and len(result.hulls) == 1
    assert any("not watertight" in w for w in result.warnings)
    assert 1.0 <= result.volume / closed.volume < 1.1  # the remeshing inflates a little


def test_empty_and_invalid_meshes_are_rejected():
    with pytest.raises(ExportError, match="non-empty"):
        decompose_mesh(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int)))
    with pytest.raises(SceneFormatError, match="empty"):
        Part("door", "door", Joint("revolute", lower=0, upper=1), mesh=trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int)))


def test_planar_hull_is_thickened_and_a_needle_dropped():
    square = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], float)
    hull, warning = clean_hull(square, 0.001)
    assert hull is not None and "thickened" in warning
    assert np.isclose(hull.extents[2], 0.001) and hull.is_convex
    needle = np.array([[0, 0, 0], [0.1, 0, 0], [0.2, 1e-5, 0]], float)
    hull, warning = clean_hull(needle, 0.001)
    assert hull is None and "degenerate" in warning


def test_fallback_of_nearly_convex_components_is_their_hulls():
    mesh = trimesh.util.concatenate([box((0, 0, 0), (0.1, 0.1, 0.1)), box((0.3, 0, 0), (0.4, 0.1, 0.2))])
    pieces, method = fallback_pieces(mesh, CollisionConfig())
    assert method == "fallback_hull" and len(pieces) == 2


def test_config_validation():
    from funart.errors import ConfigError

    with pytest.raises(ConfigError, match="threshold"):
        CollisionConfig(threshold=0.0)
    with pytest.raises(ConfigError, match="max_convex_hull"):
        CollisionConfig(max_convex_hull=0)


def test_voxel_boxes_are_an_exact_decomposition():
    g = np.stack(np.meshgrid(*[np.arange(6)] * 3, indexing="ij"), -1).reshape(-1, 3)
    keep = ~((g[:, 0] > 0) & (g[:, 0] < 5) & (g[:, 1] > 0) & (g[:, 2] > 0) & (g[:, 2] < 5))  # open-front box
    centres = g[keep] * 0.02 + 0.01
    boxes = boxes_from_voxels(centres, 0.02)
    assert np.isclose(sum(b.volume for b in boxes), keep.sum() * 0.02**3)
    assert not _inside_any(boxes, (0.06, 0.06, 0.06))
    surface = mesh_from_voxels(centres, 0.02)
    assert surface.is_watertight and np.isclose(surface.volume, keep.sum() * 0.02**3)
    np.testing.assert_allclose(surface.bounds, [[0, 0, 0], [0.12, 0.12, 0.12]], atol=1e-12)


def test_mask_only_parts_use_their_voxel_cells():
    # an object predicted as O-Voxel cells only: a 4x4x4 block base and a 4x4x1 lid on top
    g = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(5), indexing="ij"), -1).reshape(-1, 3)
    centres = g * 0.05 + 0.025
    lid_mask = np.flatnonzero(g[:, 2] == 4)
    lid = Part("lid", "lid", Joint("revolute", axis=(1, 0, 0), origin=(0, 0.2, 0.2), lower=0, upper=1.5),
               grounding=Grounding.from_points(centres[lid_mask], mask=lid_mask, mask_domain="ovoxel"))
    obj = ArticulatedObject("pred", "box", parts=[lid])
    scene = single_object_scene(obj)
    voxels = {"pred": ObjectVoxels(centres, 0.05)}
    result = decompose_scene(scene, FAST_CONFIG, voxels=voxels, progress=False)
    assert result["pred", "lid"].method == "voxel_boxes" and len(result["pred", "lid"].hulls) == 1
    assert np.isclose(result["pred", "lid"].volume, 16 * 0.05**3)
    assert np.isclose(result["pred", "base"].volume, 64 * 0.05**3)
    assert result.body_mesh(obj, "lid").is_watertight
    # without the cells the body has no geometry, and says so
    bare = decompose_scene(scene, FAST_CONFIG, progress=False)
    assert bare["pred", "lid"].method == "none" and bare["pred", "lid"].warnings
    with pytest.raises(ExportError, match="out of range"):
        ObjectVoxels(centres[:10], 0.05).select(lid_mask, "pred/lid.grounding.mask")
