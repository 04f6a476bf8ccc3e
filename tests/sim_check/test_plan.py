"""Plan checks with obstacles, swept volumes, and the CLI text forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from funart.errors import SimCheckError
from funart.export.mjcf import build_mjspec
from funart.geometry import make_transform
from funart.sim_check.model import Obstacle, SimModel
from funart.sim_check.plan import check_motion, dedupe_points, plan_check, swept_samples, swept_volume
from funart.sim_check.plan_cli import load_obstacles, parse_motion, parse_obstacle

from helpers import cabinet, scene_of


@pytest.fixture(scope="module")
def cab():
    return scene_of(cabinet())


def test_obstacle_box_blocks_the_door(cab):
    scene, coll = cab
    # a 10 cm box 0.3 m in front of the door, in its swing: the door's far corner (r = 0.596 m)
    # meets the box's near face; the box's nearest point is (0.05, -0.52) -> angle ~ 25-35 deg
    box = Obstacle("arm_link", "box", (0.05, 0.05, 0.2), make_transform(translation=(0.1, -0.57, 0.2)))
    r = plan_check(scene, coll, "cab", "door", 1.5, obstacles=[box])
    assert not r.free and r.first_block.partner == "obstacle__arm_link__0" and r.first_block.partner_class == "obstacle"
    assert 0.3 < r.first_block.value < 0.7 and r.reached < r.first_block.value
    assert r.first_block.penetration_m > 0.002 and r.within_limits
    # without the obstacle the same motion is free; up to just before the contact it is free too
    assert plan_check(scene, coll, "cab", "door", 1.5).free
    assert plan_check(scene, coll, "cab", "door", r.reached - 0.01, obstacles=[box]).free


def test_capsule_and_sphere_obstacles_and_start_state(cab):
    scene, coll = cab
    sphere = Obstacle("hand", "sphere", (0.05,), make_transform(translation=(0.0, -0.45, 0.66)))
    sim = SimModel(build_mjspec(scene, coll), obstacles=[sphere])
    r = check_motion(sim, "cab", "drawer", 0.35)
    assert not r.free and r.first_block.partner_class == "obstacle"
    # the drawer front (y = -0.27 at rest) meets the sphere surface (y = -0.40) at ~0.13 m
    assert r.first_block.value == pytest.approx(0.132, abs=0.01)
    # starting from an opened drawer, closing it is free
    assert check_motion(sim, "cab", "drawer", 0.0, start={"drawer": 0.05}).free
    cap = Obstacle("forearm", "capsule", (0.03, 0.3), make_transform(np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0.0]]), (0.0, -0.3, 0.66)))
    sim = SimModel(build_mjspec(scene, coll), obstacles=[cap])
    r = check_motion(sim, "cab", "drawer", 0.2)
    assert not r.free and r.first_block.value == pytest.approx(0.0, abs=0.005)  # already touching: blocked at once


def test_obstacle_overlapping_at_start_blocks_immediately(cab):
    scene, coll = cab
    inside = Obstacle("stuck", "box", (0.05, 0.05, 0.05), make_transform(translation=(0.1, -0.28, 0.2)))
    r = plan_check(scene, coll, "cab", "door", 1.0, obstacles=[inside])
    assert not r.free and r.first_block.value == 0.0 and r.reached == 0.0


def test_mesh_obstacle(cab):
    scene, coll = cab
    mesh = trimesh.creation.icosphere(radius=0.05)
    ob = Obstacle("blob", "mesh", (), make_transform(translation=(0.1, -0.57, 0.2)), mesh)
    r = plan_check(scene, coll, "cab", "door", 1.5, obstacles=[ob])
    assert not r.free and r.first_block.partner == "obstacle__blob__0"


def test_outside_limits_reported(cab):
    scene, coll = cab
    r = plan_check(scene, coll, "cab", "door", 2.5)
    assert not r.within_limits


def _inset_points(mesh: trimesh.Trimesh, frac: float = 0.02) -> np.ndarray:
    c = mesh.vertices.mean(0)
    return mesh.vertices + frac * (c - mesh.vertices)


@pytest.mark.parametrize("part, hi", [("door", math.pi / 2), ("drawer", 0.35)])
def test_swept_volume_contains_the_part_at_every_sample(cab, part, hi):
    scene, coll = cab
    sim = SimModel(build_mjspec(scene, coll))
    sv = swept_volume(sim, "cab", part, 0.0, hi)
    assert sv.watertight and sv.mesh.is_watertight and sv.mesh.volume > 0
    obj = scene.object("cab")
    probe_q = list(sv.values) + [0.5 * (sv.values[0] + sv.values[1])]  # also between samples
    for q in probe_q:
        T = obj.T_world_obj @ obj.T_obj_part(part, {part: float(q)})
        for h in coll.hulls("cab", part):
            pts = _inset_points(h.copy().apply_transform(T))
            assert sv.mesh.contains(pts).all(), (part, q)
    if part == "drawer":
        assert len(sv.values) == 2  # a translation needs only its ends
        front_sweep = 0.596 * 0.396 * (0.018 + 0.35)  # the front panel alone, swept 0.35 m
        assert front_sweep < sv.mesh.volume < np.prod(np.ptp(sv.mesh.bounds, axis=0))
    else:
        # a quarter cylinder of radius ~0.596 m over the door's 0.369 m height
        assert sv.mesh.volume == pytest.approx(math.pi / 4 * 0.596**2 * 0.369, rel=0.1)


def test_swept_samples_chord_bound():
    v = swept_samples("hinge", 0.0, math.pi / 2, 0.5, 0.002, math.radians(10))
    step = np.diff(v).max()
    assert 0.5 * (1 - math.cos(step / 2)) <= 0.002 + 1e-12
    assert list(swept_samples("slide", 0.0, 0.3, 1.0, 0.002, 1.0)) == [0.0, 0.3]
    with pytest.raises(SimCheckError, match="finite"):
        swept_volume(SimModel(build_mjspec(*scene_of(cabinet()))), "cab", "door", 0.0, float("nan"))


def test_dedupe_points():
    p = np.array([[0, 0, 0], [1e-8, 0, 0], [1, 0, 0]], float)
    assert len(dedupe_points(p)) == 2


def test_text_forms(tmp_path):
    assert parse_motion("cab/door=1.25") == ("cab", "door", 1.25)
    for bad in ("cab/door", "cab=1", "cab/door=x", "cab/door=nan"):
        with pytest.raises(SimCheckError):
            parse_motion(bad)
    ob = parse_obstacle("box:arm:0.05,0.05,0.3@0.2,-0.6,0.5")
    assert ob.kind == "box" and ob.size == (0.05, 0.05, 0.3) and np.allclose(ob.T_world_geom[:3, 3], [0.2, -0.6, 0.5])
    ob = parse_obstacle("capsule:c:0.03,0.2@0,0,1,0.7071068,0.7071068,0,0")
    assert np.allclose(ob.T_world_geom[:3, 2], [0, -1, 0], atol=1e-6)  # 90 deg about x: local z -> -y
    for bad in ("box:arm:0.05,0.05@0,0,0", "cone:x:1@0,0,0", "box:arm:0.1,0.1,0.1", "box:a b:1,1,1@0,0,0", "sphere:s:-1@0,0,0"):
        with pytest.raises(SimCheckError):
            parse_obstacle(bad)
    (tmp_path / "obs.json").write_text('[{"name": "a", "kind": "sphere", "size": [0.1], "pos": [0, 0, 1]}]')
    assert load_obstacles(tmp_path / "obs.json")[0].size == (0.1,)
    (tmp_path / "bad.json").write_text('{"name": "a"}')
    with pytest.raises(SimCheckError, match="expected a JSON list"):
        load_obstacles(tmp_path / "bad.json")


def test_duplicate_obstacle_names_and_flat_mesh(cab):
    scene, coll = cab
    a = Obstacle("a", "sphere", (0.1,))
    with pytest.raises(SimCheckError, match="duplicate names"):
        SimModel(build_mjspec(scene, coll), obstacles=[a, a])
    flat = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], faces=[[0, 1, 2], [1, 3, 2]])
    with pytest.raises(SimCheckError, match="flat"):
        Obstacle("f", "mesh", (), np.eye(4), flat)


def test_plan_on_an_exported_mjcf(tmp_path, cab):
    from funart.export.mjcf import export_mjcf

    scene, coll = cab
    xml = export_mjcf(scene, coll, tmp_path / "mjcf")
    box = Obstacle("arm_link", "box", (0.05, 0.05, 0.2), make_transform(translation=(0.1, -0.57, 0.2)))
    sim = SimModel.from_mjcf(xml, obstacles=[box])
    r = check_motion(sim, "cab", "door", 1.5)
    direct = plan_check(scene, coll, "cab", "door", 1.5, obstacles=[box])
    assert not r.free and r.first_block.value == pytest.approx(direct.first_block.value, abs=1e-6)
    with pytest.raises(SimCheckError, match="not found"):
        SimModel.from_mjcf(tmp_path / "missing.xml")
