"""check_scene end to end: room contacts, write-back (scores, fusion, clipping, direction), reports."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from funart.geometry import make_transform
from funart.scene import Joint, Room, Scores, load_scene, save_scene
from funart.sim_check.confidence import FusionModel
from funart.sim_check.report import summary_markdown, write_report
from funart.sim_check.runner import CheckConfig, check_scene, model_interval, write_back

from helpers import DOOR_JOINT, DRAWER_JOINT, cabinet, scene_of


def test_room_wall_limits_the_door_and_placement_is_checked():
    # cabinet against the west wall: its left side 5 mm from the wall, front facing -y... turned so
    # the door swings toward the wall
    T = make_transform(np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1.0]]), (0.8, 1.0, 0.0))  # front faces -x
    scene, coll = scene_of(cabinet(T_world_obj=T), room=Room(3.0, 3.0))
    rep = check_scene(scene, coll)
    js = rep.joint("cab", "door")
    assert js.first_contact_upper is not None and js.first_contact_upper.partner == "room__wall_west"
    assert js.first_contact_upper.partner_class == "room"
    assert "collides_in_range" in js.flags and js.free_fraction < 1.0
    place = rep.objects[0].placement
    assert place["flags"] == [] and place["min_room_distance_m"] == pytest.approx(0.0, abs=1e-6)  # on the floor
    # a cabinet pushed 5 cm into the south wall
    T2 = make_transform(translation=(1.5, 0.2, 0.0))
    rep = check_scene(*scene_of(cabinet(T_world_obj=T2), room=Room(3.0, 3.0)))
    assert "base_penetrates_room" in rep.objects[0].placement["flags"]


def test_overlapping_objects_flagged():
    a = cabinet("a", T_world_obj=make_transform(translation=(1.0, 1.0, 0.0)))
    b = cabinet("b", T_world_obj=make_transform(translation=(1.5, 1.0, 0.0)))
    rep = check_scene(*scene_of(a, b, room=Room(3.0, 3.0)))
    assert "base_overlaps_object" in rep.objects[0].placement["flags"] and "b" in rep.objects[0].placement["overlaps"]


def predicted_cabinet():
    door = Joint("revolute", axis=(0, 0, 1), origin=DOOR_JOINT.origin, lower=-math.pi / 2, upper=0.0)  # correct, flipped sign
    drawer = DRAWER_JOINT.with_limits(0.0, 0.6)  # too long: the drawer leaves its carcass
    return cabinet(door=door, drawer=drawer, scores={"door": Scores(predictor=0.7), "drawer": Scores(predictor=0.9)})


def test_write_back_scores_fusion_and_clipping():
    scene, coll = scene_of(predicted_cabinet())
    rep = check_scene(scene, coll, CheckConfig(resolve_direction=True))
    fusion = FusionModel(a=0.0, b=1.0, prior_logit=0.0)
    changes = write_back(scene, rep, fusion, clip_ranges=True)
    obj = scene.object("cab")
    door, drawer = obj.part("door"), obj.part("drawer")
    js_door = rep.joint("cab", "door")
    assert door.scores.simulation == pytest.approx(js_door.confidence) and door.scores.predictor == 0.7
    assert door.scores.fused == pytest.approx(fusion.fuse(0.7, js_door.confidence))
    # the door range [-pi/2, 0] about +z is resolved to [0, pi/2] about -z: the ground-truth joint
    assert door.joint.axis == (0.0, 0.0, -1.0) and door.joint.lower == 0.0 and door.joint.upper == pytest.approx(math.pi / 2)
    assert door.extras["sim_check"]["direction"]["flipped"]
    assert any("direction resolved" in c for c in changes)
    # the drawer cannot go 0.6 m: its back hits nothing, but it leaves the carcass -> flagged, range kept
    assert "leaves_parent" in drawer.extras["sim_check"]["flags"]
    assert drawer.free_range == (0.0, 0.6)


def test_clip_ranges_to_free_interval(tmp_path):
    door = DOOR_JOINT.with_limits(-0.8, math.pi / 2)  # the negative side pushes into the carcass
    scene, coll = scene_of(cabinet(door=door, scores={"door": Scores(predictor=0.6)}))
    rep = check_scene(scene, coll)
    write_back(scene, rep, FusionModel(), clip_ranges=True)
    part = scene.object("cab").part("door")
    lo, hi = part.joint.limits
    assert -0.02 < lo <= 0.0 and hi == pytest.approx(math.pi / 2)
    assert part.free_range == (lo, hi) and part.extras["sim_check"]["original_limits"] == [-0.8, math.pi / 2]
    save_scene(scene, tmp_path / "s")
    back = load_scene(tmp_path / "s").object("cab").part("door")
    assert back.joint.limits == (lo, hi) and back.scores.simulation == part.scores.simulation


def test_ground_truth_untouched_unless_asked():
    scene, coll = scene_of(cabinet(door=DOOR_JOINT.with_limits(-0.5, 1.0)))
    rep = check_scene(scene, coll)
    write_back(scene, rep, FusionModel(), clip_ranges=True)
    part = scene.object("cab").part("door")
    assert part.scores is None and part.joint.limits == (-0.5, 1.0) and part.free_range is None
    assert "wrong_range" in part.extras["sim_check"]["flags"]
    write_back(scene, rep, FusionModel(), score_ground_truth=True)
    assert part.scores.simulation == pytest.approx(rep.joint("cab", "door").confidence)


def test_model_interval_follows_the_resolved_axis():
    scene, coll = scene_of(predicted_cabinet())
    from funart.sim_check.runner import build_sim

    sim, _ = build_sim(scene, coll)
    rep = check_scene(scene, coll, CheckConfig(resolve_direction=True), sim=sim)
    js = rep.joint("cab", "door")  # resolved: axis -z, the model's joint axis is +z
    assert model_interval(sim, scene, js) == (-js.free_range[1], -js.free_range[0])
    write_back(scene, rep, FusionModel())
    assert model_interval(sim, scene, js) == (-js.free_range[1], -js.free_range[0])


def test_reports_json_summary_picture(tmp_path):
    scene, coll = scene_of(cabinet(door=Joint("revolute", axis=(0, 0, 1), origin=DOOR_JOINT.origin, lower=0.0, upper=1.5)))
    rep = check_scene(scene, coll)
    written = write_report(rep, scene, tmp_path)
    data = json.loads((tmp_path / "report.json").read_text())
    j = {x["part"]: x for x in data["objects"][0]["joints"]}
    assert set(j) == {"door", "drawer"}
    door = j["door"]
    for key in ("free_range", "first_contact_upper", "max_penetration_m", "flags", "confidence", "samples", "mirror", "step"):
        assert key in door
    assert len(door["samples"]["values"]) == door["n_samples"] == len(door["samples"]["collided"])
    assert door["first_contact_upper"]["partner"] == "cab__base"
    assert (tmp_path / "objects" / "cab.json").is_file()
    png = tmp_path / "pictures" / "cab__door.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = written["summary"].read_text()
    assert "Worst sweep: cab/door" in md and "pictures/cab__door.png" in md and "wrong_direction" in md
    assert summary_markdown(rep, {}).count("| cab/") == 2
