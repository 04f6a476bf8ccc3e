"""Collision geometry per body: never empty, tight, cavities kept; CoACD on closed curved parts,
its failures falling back to pieces that follow the surface; degenerate hulls; mask-only parts."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import trimesh

from funart.errors import ConfigError, ExportError, SceneFormatError
from funart.export import coacd_runner
from funart.export.collision import FAST_CONFIG, CollisionConfig, clean_hull, decompose_mesh, decompose_scene, plan_pieces
from funart.export.fixtures import box, demo_cabinet
from funart.export.voxels import ObjectVoxels, boxes_from_voxels, mesh_from_voxels
from funart.scene import Grounding, Joint, Part, single_object_scene
from funart.scene.objects import ArticulatedObject

CRASH = (sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)")


def _inside_any(hulls, point) -> bool:
    return any(h.contains([point])[0] for h in hulls)


def _soup(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Triangle soup with every face twice back to back: how PartNet-Mobility meshes come."""
    tri = np.concatenate([mesh.triangles, mesh.triangles[:, ::-1]])
    return trimesh.Trimesh(tri.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3), process=False)


def _ring(radius=0.03, tube=0.01) -> trimesh.Trimesh:
    """A small closed torus: curved and concave (its hole must stay free), 8 cm across."""
    return trimesh.creation.torus(major_radius=radius, minor_radius=tube, major_sections=24, minor_sections=12)


def test_default_hulls_are_convex_tight_and_keep_cavities(cabinet_scene, cabinet_collision):
    obj = cabinet_scene.objects[0]
    for (o, body), result in cabinet_collision.items():
        assert result.hulls and result.method in ("convex", "surface", "coacd"), (body, result.method, result.warnings)
        for h in result.hulls:
            assert h.is_watertight and h.is_convex and h.volume > 0
        mesh = obj.base_mesh if body == "base" else obj.part(body).mesh
        assert 0.98 < result.volume / mesh.volume < 1.05, (body, result.volume / mesh.volume)
    # the open compartments, the drawer's interior and the handle gap stay empty
    assert not _inside_any(cabinet_collision.hulls("cab", "base"), (0.0, 0.0, 0.3))
    assert not _inside_any(cabinet_collision.hulls("cab", "base"), (0.0, 0.0, 0.7))
    assert not _inside_any(cabinet_collision.hulls("cab", "drawer"), (0.0, 0.0, 0.7))
    handle_gap = (0.23, -0.28, 0.33)  # between the bar (y -0.305..-0.29) and the slab (y > -0.27)
    assert not _inside_any(cabinet_collision.hulls("cab", "door"), handle_gap)
    assert _inside_any(cabinet_collision.hulls("cab", "door"), (0.23, -0.2975, 0.33))  # the bar itself


def test_the_same_input_gives_the_same_hulls(tmp_path):
    mesh = demo_cabinet().part("door").mesh
    first = decompose_mesh(mesh, FAST_CONFIG, cache_dir=tmp_path)
    second = decompose_mesh(mesh, FAST_CONFIG, cache_dir=tmp_path)
    assert not first.cached and second.cached and second.method == first.method and second.pieces == first.pieces
    again = decompose_mesh(mesh, FAST_CONFIG)  # no cache: recomputed, byte for byte the same
    for a, b, c in zip(first.hulls, second.hulls, again.hulls, strict=True):
        np.testing.assert_array_equal(a.vertices, b.vertices)
        np.testing.assert_array_equal(a.vertices, c.vertices)


def test_a_soup_carcass_of_two_face_pieces_gets_hollow_geometry():
    # what left 4 PartNet-Mobility bases without collision: every face its own 2-face component
    outer = box((-0.3, -0.25, 0.0), (0.3, 0.25, 0.8))
    panels = [box((-0.3, -0.25, 0.0), (0.3, 0.25, 0.018)), box((-0.3, -0.25, 0.782), (0.3, 0.25, 0.8)),
              box((-0.3, -0.25, 0.0), (-0.282, 0.25, 0.8)), box((0.282, -0.25, 0.0), (0.3, 0.25, 0.8)),
              box((-0.3, 0.232, 0.0), (0.3, 0.25, 0.8))]  # open front
    carcass = _soup(trimesh.util.concatenate(panels))
    assert max(len(c.faces) for c in carcass.split(only_watertight=False)) <= 2
    result = decompose_mesh(carcass, CollisionConfig())
    assert result.hulls and result.method in ("convex", "surface") and not result.warnings
    assert any("welded" in n for n in result.notes) and any("back-to-back" in n for n in result.notes)
    assert not _inside_any(result.hulls, (0.0, 0.0, 0.4))  # hollow
    # both faces of every panel are covered (an open soup: its panels' insides are not filled)
    faces = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.018), (0.0, 0.0, 0.782), (0.0, 0.0, 0.8), (-0.3, 0.0, 0.4), (-0.282, 0.0, 0.4),
             (0.282, 0.0, 0.4), (0.3, 0.0, 0.4), (0.0, 0.232, 0.4), (0.0, 0.25, 0.4)]
    assert all(_inside_any(result.hulls, p) for p in faces)
    assert result.volume <= sum(p.volume for p in panels) * 1.01 and result.volume < 0.2 * outer.volume


def test_an_open_non_watertight_drawer_stays_open():
    b = box((-0.2, -0.15, 0.0), (0.2, 0.15, 0.2))
    drawer = trimesh.Trimesh(b.vertices, b.faces[b.face_normals[:, 2] < 0.5], process=False)  # no top, single-sided
    assert not drawer.is_watertight
    result = decompose_mesh(drawer, CollisionConfig())
    assert result.method == "surface" and len(result.hulls) == 5
    assert not _inside_any(result.hulls, (0.0, 0.0, 0.1))


def test_coacd_runs_on_a_closed_curved_part_and_keeps_its_hole():
    ring = _ring()
    pieces, _ = plan_pieces(ring, CollisionConfig())
    assert [p.kind for p in pieces] == ["coacd"]
    result = decompose_mesh(ring, CollisionConfig())
    assert result.method == "coacd" and result.coacd_failure is None and len(result.hulls) >= 4
    assert not _inside_any(result.hulls, (0.0, 0.0, 0.0))  # the hole
    assert result.volume / ring.volume < 1.5
    assert decompose_mesh(ring, CollisionConfig()).pieces == result.pieces  # deterministic


def test_a_coacd_crash_falls_back_to_pieces_that_follow_the_surface(monkeypatch, tmp_path):
    monkeypatch.setattr(coacd_runner, "WORKER_COMMAND", CRASH)  # a worker that dies of SIGSEGV
    ring = _ring()
    result = decompose_mesh(ring, CollisionConfig(), cache_dir=tmp_path)
    assert result.method == "fallback" and result.coacd_failure == "crash" and result.hulls
    assert any("crash" in w and "-11" in w for w in result.warnings)
    assert not _inside_any(result.hulls, (0.0, 0.0, 0.0))  # the hole stays free, not one bounding hull
    assert result.volume < 1.5 * ring.volume
    assert list(tmp_path.iterdir()) == []  # a failure is never cached


def test_the_safety_timeout_falls_back_the_same_way(tmp_path):
    result = decompose_mesh(_ring(), CollisionConfig(timeout_s=0.01), cache_dir=tmp_path)  # too short to even start
    assert result.method == "fallback" and result.coacd_failure == "timeout" and result.hulls
    assert any("no result within 0.01 s" in w for w in result.warnings)
    assert list(tmp_path.iterdir()) == []


def test_a_body_of_needles_still_gets_its_thickened_box():
    needles = trimesh.Trimesh([[0, 0, 0], [0.3, 0, 0], [0.6, 0, 0], [0, 0, 0.001 * 1e-3]], [[0, 1, 2], [0, 2, 3]], process=False)
    result = decompose_mesh(needles, CollisionConfig())
    assert len(result.hulls) == 1 and result.hulls[0].is_volume
    assert np.all(result.hulls[0].extents >= 0.001 - 1e-9) and np.isclose(result.hulls[0].extents[0], 0.6)


def test_empty_and_invalid_meshes_are_rejected():
    with pytest.raises(ExportError, match="non-empty"):
        decompose_mesh(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int)))
    with pytest.raises(ExportError, match="non-finite"):
        decompose_mesh(trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]], [[0, 1, 2]], process=False))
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


def test_config_validation():
    with pytest.raises(ConfigError, match="threshold"):
        CollisionConfig(threshold=0.0)
    with pytest.raises(ConfigError, match="max_convex_hull"):
        CollisionConfig(max_convex_hull=0)
    with pytest.raises(ConfigError, match="coacd_max_faces"):
        CollisionConfig(coacd_max_faces=10)
    with pytest.raises(ConfigError, match="box_aligned_min"):
        CollisionConfig(box_aligned_min=1.5)


def test_coacd_search_is_sized_to_the_component():
    c = CollisionConfig()
    small, large = c.coacd_params(0.05), c.coacd_params(0.5)
    assert small["mcts_iterations"] < large["mcts_iterations"] == c.mcts_iterations
    assert small["resolution"] < large["resolution"] == c.resolution
    assert small["preprocess_mode"] == large["preprocess_mode"] == "off" and small["real_metric"]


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
    # without the cells the body has no geometry, says so, and the scene lists it as missing
    bare = decompose_scene(scene, FAST_CONFIG, progress=False)
    assert bare["pred", "lid"].method == "none" and bare["pred", "lid"].warnings
    assert bare.missing() == ["pred/base", "pred/lid"]
    with pytest.raises(ExportError, match="out of range"):
        ObjectVoxels(centres[:10], 0.05).select(lid_mask, "pred/lid.grounding.mask")


def _tilted_cabinet() -> ArticulatedObject:
    """A carcass (open front) with a drawer in it, 2 mm clearance all round, turned so that no
    face lies along an axis: closed curved-looking solids for the planner, so CoACD's turn."""
    from funart.export.fixtures import _difference

    carcass = _difference(box((-0.3, -0.25, 0.0), (0.3, 0.25, 0.5)), [box((-0.282, -0.3, 0.018), (0.282, 0.232, 0.482))])
    drawer = _difference(box((-0.28, -0.25, 0.02), (0.28, 0.23, 0.48)), [box((-0.265, -0.235, 0.035), (0.265, 0.215, 0.6))])
    R = trimesh.transformations.rotation_matrix(np.radians(35), [1, 1, 1])
    carcass.apply_transform(R), drawer.apply_transform(R)
    axis = R[:3, :3] @ np.array([0.0, -1.0, 0.0])
    part = Part("drawer", "drawer", Joint("prismatic", axis=tuple(axis), origin=(0, 0, 0), lower=0, upper=0.3), mesh=drawer)
    return ArticulatedObject("tilted", "cabinet", base_mesh=carcass, parts=[part])


def test_a_drawer_does_not_collide_at_rest_with_its_carcass_fallback(monkeypatch):
    from funart.sim_check import CheckConfig
    from funart.sim_check.runner import build_sim

    obj = _tilted_cabinet()
    assert [p.kind for p in plan_pieces(obj.base_mesh, CollisionConfig())[0]] == ["coacd"]
    monkeypatch.setattr(coacd_runner, "WORKER_COMMAND", CRASH)
    scene = single_object_scene(obj)
    collision = decompose_scene(scene, CollisionConfig(), progress=False)
    assert {r.method for _, r in collision.items()} == {"fallback"}
    centre = trimesh.transformations.rotation_matrix(np.radians(35), [1, 1, 1])[:3, :3] @ np.array([0.0, 0.0, 0.25])
    assert not _inside_any(collision.hulls("tilted", "base"), centre)  # the carcass stays hollow
    assert not _inside_any(collision.hulls("tilted", "drawer"), centre)  # and the drawer open
    sim, _ = build_sim(scene, collision, CheckConfig(include_room=False))
    sim.reset()
    geoms, dist = sim.collide()
    body = sim.model.geom_bodyid[geoms]
    drawer = sim.part_body("tilted", "drawer")
    pairs = (body[:, 0] == drawer) ^ (body[:, 1] == drawer)
    worst = max(0.0, -float(dist[pairs].min())) if pairs.any() else 0.0
    assert worst <= 0.002, f"the drawer penetrates its carcass's fallback geometry by {worst * 1000:.1f} mm at rest"
