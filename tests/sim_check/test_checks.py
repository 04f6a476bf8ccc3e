"""Each plausibility check on a hand-made case: the pure function, then the flag in a full check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from funart.geometry import make_transform
from funart.scene import Joint, Scores
from funart.sim_check import checks
from funart.sim_check.runner import CheckConfig, check_scene

from helpers import DOOR_HINGE, DOOR_JOINT, DRAWER_JOINT, assemble, box, cabinet, carcass_boxes, door_boxes, scene_of

CFG = CheckConfig(include_room=False)


def run(obj_res, **kw):
    scene, coll = scene_of(obj_res, **kw)
    return check_scene(scene, coll, CFG)


# ---- pure functions -----------------------------------------------------------------------------
def test_rest_outside_range():
    assert not checks.rest_outside_range(0.0, 1.0)
    assert not checks.rest_outside_range(-1.0, 0.0)
    assert checks.rest_outside_range(0.2, 1.0)
    assert checks.rest_outside_range(-1.0, -0.1)


def test_detached():
    assert checks.detached(0.05, 0.01) and not checks.detached(0.002, 0.01)


def test_aabb_overlap_and_leaves_parent():
    part = np.array([[0, 0, 0], [1, 1, 1]], float)
    parent = np.array([[0.5, 0, 0], [3, 1, 1]], float)
    assert checks.aabb_overlap(checks.aabb(part), checks.aabb(parent))
    assert not checks.aabb_overlap(checks.aabb(part), checks.aabb(parent + [2.0, 0, 0]))
    x = np.array([1.0, 0, 0])
    assert not checks.leaves_parent(part, parent, x, (0.0, 1.5))
    assert checks.leaves_parent(part, parent, x, (0.0, 3.0))  # pulled past the parent's far side
    assert checks.leaves_parent(part, parent, x, (-0.6, 0.0))  # leaves on the other side


def test_axis_edge_distance():
    pts = np.array([[0, 0, 0], [0.5, 0.02, 0.8]], float)  # a door slab
    z = np.array([0, 0, 1.0])
    assert checks.axis_edge_distance(pts, np.array([0, 0, 0.4]), z) == pytest.approx(0.0)  # on its edge
    assert checks.axis_edge_distance(pts, np.array([-0.3, 0.0, 0.4]), z) == pytest.approx(0.3)
    assert not checks.axis_far_from_part(pts, np.array([-0.02, 0.0, 0.0]), z)
    assert checks.axis_far_from_part(pts, np.array([-0.5, -0.4, 0.0]), z)
    # an axis through the middle of the face: 0.25 m from the nearest edge of the box
    assert checks.axis_edge_distance(pts, np.array([0.25, 0.0, 0.4]), np.array([0, 1.0, 0])) == pytest.approx(0.25)
    # a horizontal axis lying in the front face crosses the vertical edges, but runs 0.4 m from
    # the edges parallel to it: far for a hinge
    x = np.array([1.0, 0, 0])
    assert checks.axis_edge_distance(pts, np.array([0.25, 0.0, 0.4]), x) == pytest.approx(0.0)
    assert checks.axis_edge_distance(pts, np.array([0.25, 0.0, 0.4]), x, parallel_only=True) == pytest.approx(0.4)
    assert checks.axis_far_from_part(pts, np.array([0.25, 0.0, 0.4]), x)
    assert not checks.axis_far_from_part(pts, np.array([0.25, 0.0, 0.8]), x)  # a flap's top edge


def test_direction_flags_taxonomy():
    f = checks.direction_flags
    assert f(True, False, False, False, None) == []
    assert f(True, False, True, False, False) == ["blocked_near_rest", "wrong_direction"]
    assert f(True, False, True, False, True) == ["blocked_near_rest", "blocked_both_directions"]
    assert f(True, True, True, False, None) == ["blocked_near_rest", "wrong_range"]
    assert f(True, True, True, True, None) == ["blocked_near_rest", "blocked_both_directions"]
    assert f(True, False, True, False, None) == ["blocked_near_rest"]  # no mirror swept


def test_axis_mismatch():
    assert checks.axis_mismatch(np.array([0, 0, 1.0]), np.array([0, 0, 1.0])) == (False, 1.0)
    assert checks.axis_mismatch(np.array([0, 0, 1.0]), np.array([0, 0, -1.0])) == (False, -1.0)
    assert checks.axis_mismatch(np.array([0, 0, 1.0]), np.array([0, 1.0, 0]))[0]


def test_scene_joint_sign_relates_scene_and_mujoco_values():
    """A turned cabinet: the exported joint follows the scene axis (+1); the opposite axis, as a
    resolved direction before write-back, is -1; an axis the model does not have is a mismatch."""
    from funart.geometry import rotation_about_axis
    from funart.sim_check.runner import build_sim

    T = make_transform(rotation_about_axis((0, 0, 1), 0.7), (1.0, 2.0, 0.0))
    scene, coll = scene_of(cabinet(T_world_obj=T))
    sim, _ = build_sim(scene, coll)
    obj = scene.object("cab")
    door = obj.part("door").joint.axis_array
    assert checks.scene_joint_sign(sim, obj, "door") == (False, 1.0)
    assert checks.scene_joint_sign(sim, obj, "door", -door) == (False, -1.0)
    assert checks.scene_joint_sign(sim, obj, "drawer")[1] == 1.0
    assert checks.scene_joint_sign(sim, obj, "door", np.array([1.0, 0.0, 0.0]))[0]


# ---- flags in a full check ----------------------------------------------------------------------
def test_ground_truth_cabinet_is_clean():
    rep = run(cabinet())
    for js in rep.joints:
        assert js.flags == (), (js.part, js.flags)
        assert js.free_fraction == 1.0 and js.confidence > 0.9
        assert js.rest_parent_distance_m == pytest.approx(0.002, abs=1e-4)


def test_wrong_direction_door_and_drawer():
    bad_door = Joint("revolute", axis=(0, 0, 1), origin=DOOR_HINGE, lower=0.0, upper=math.pi / 2)
    bad_drawer = Joint("prismatic", axis=(0, 1, 0), origin=(0, 0, 0.6), lower=0.0, upper=0.35)
    rep = run(cabinet(door=bad_door, drawer=bad_drawer))
    for part in ("door", "drawer"):
        js = rep.joint("cab", part)
        assert "blocked_near_rest" in js.flags and "wrong_direction" in js.flags, js.flags
        assert js.first_contact_upper.partner == "cab__base" and js.first_contact_upper.partner_class == "parent"
        assert js.mirror is not None and js.mirror.free_fraction == 1.0 and not js.mirror.blocked_near_rest
        assert js.confidence < 0.1


def test_wrong_range_two_sided():
    rep = run(cabinet(door=DOOR_JOINT.with_limits(-1.0, math.pi / 2)))
    js = rep.joint("cab", "door")
    assert "wrong_range" in js.flags and "blocked_near_rest" in js.flags
    assert js.free_range[0] > -0.02 and js.free_range[1] == pytest.approx(math.pi / 2)
    assert 0.4 < js.free_fraction < 0.62


def test_blocked_both_directions_axis_through_the_middle():
    door = Joint("revolute", axis=(0, 0, 1), origin=(0.0, -0.26, 0.2), lower=0.0, upper=math.pi / 2)
    rep = run(cabinet(door=door))
    js = rep.joint("cab", "door")
    assert "blocked_both_directions" in js.flags and js.mirror is not None and js.mirror.blocked_near_rest


def test_collides_in_range_with_a_neighbour():
    # a post 0.33 m in front of the cabinet, in the door's swing (hit near 48 degrees)
    T = make_transform(translation=(0.0, -0.6, 0.0))
    other = assemble("wall", [box((-0.02, -0.02, 0.0), (0.02, 0.02, 0.8))], [])
    other[0].T_world_obj = T
    scene, coll = scene_of(cabinet(), other)
    rep = check_scene(scene, coll, CFG)
    js = rep.joint("cab", "door")
    assert "collides_in_range" in js.flags and "blocked_near_rest" not in js.flags
    assert js.first_contact_upper.partner == "wall__base" and js.first_contact_upper.partner_class == "object"
    assert 0.7 < js.first_contact_upper.value < 0.85 and 0.4 < js.free_fraction < 0.55


def test_detached_door():
    far = [box(b.bounds[0] - [0, 0.08, 0], b.bounds[1] - [0, 0.08, 0]) for b in door_boxes()]
    obj = assemble("cab", carcass_boxes(), [("door", "door", DOOR_JOINT, far)])
    js = run(obj).joint("cab", "door")
    assert "detached" in js.flags and js.rest_parent_distance_m == pytest.approx(0.082, abs=1e-3)
    assert js.confidence < 0.35


def test_leaves_parent_drawer():
    rep = run(cabinet(drawer=DRAWER_JOINT.with_limits(0.0, 0.9)))
    js = rep.joint("cab", "drawer")
    assert "leaves_parent" in js.flags
    assert "leaves_parent" not in run(cabinet()).joint("cab", "drawer").flags


def test_axis_far_from_part():
    door = Joint("revolute", axis=(0, 0, -1), origin=(-0.9, -0.6, 0.2), lower=0.0, upper=math.pi / 2)
    js = run(cabinet(door=door)).joint("cab", "door")
    assert "axis_far_from_part" in js.flags
    assert js.notes["axis_edge_distance_m"] > 0.3


def test_axis_far_from_part_horizontal_axis_through_the_door():
    door = Joint("revolute", axis=(1, 0, 0), origin=(0.0, -0.27, 0.2), lower=0.0, upper=0.3)
    js = run(cabinet(door=door)).joint("cab", "door")
    assert "axis_far_from_part" in js.flags and js.notes["axis_edge_distance_m"] == pytest.approx(0.18, abs=0.01)
    assert "axis_far_from_part" not in run(cabinet()).joint("cab", "door").flags


def test_detaches_in_range_hinge_in_front_of_the_carcass():
    # the hinge 6 cm in front of the door's own (too near for axis_far_from_part): the door swings free of everything, away from the carcass
    hinge = (DOOR_HINGE[0], DOOR_HINGE[1] - 0.06, DOOR_HINGE[2])
    js = run(cabinet(door=Joint("revolute", (0, 0, -1), hinge, 0.0, math.pi / 2))).joint("cab", "door")
    assert js.free_fraction == 1.0 and "detaches_in_range" in js.flags and "axis_far_from_part" not in js.flags
    assert js.notes["attachment_gap_m"]["largest"] > 0.07 and js.confidence < 0.5
    rep = run(cabinet())
    assert all("detaches_in_range" not in j.flags for j in rep.joints)


def inset_door(joint):
    slab = [box((-0.28, -0.25, 0.02), (0.28, -0.232, 0.39))]
    return assemble("cab", carcass_boxes(), [("door", "door", joint, slab)])


def test_opens_into_parent():
    # hinged on its back-right edge, opening inward into the empty lower compartment: free, but inward
    inward = Joint("revolute", axis=(0, 0, -1), origin=(0.28, -0.232, 0.2), lower=0.0, upper=0.9)
    js = run(inset_door(inward)).joint("cab", "door")
    assert js.free_fraction == 1.0 and "opens_into_parent" in js.flags
    assert js.notes["inward_depth_m"] > 0.3  # the door's free edge swings 0.56 m * sin(0.9) into the carcass
    assert js.confidence < 0.5
    outward = Joint("revolute", axis=(0, 0, -1), origin=(-0.28, -0.25, 0.2), lower=0.0, upper=1.5)
    js = run(inset_door(outward)).joint("cab", "door")
    assert js.flags == () and js.notes["inward_depth_m"] < 0.03


def test_resolve_direction_prefers_opening_outward_when_both_sides_are_free():
    # an inset door with 2 cm side gaps, hinged mid-thickness at its left edge: both directions are
    # collision-free within 0.6 rad (inward the compartment is empty); the predicted inward one
    # is flipped to open outward
    inward_pred = Joint("revolute", axis=(0, 0, 1), origin=(-0.26, -0.241, 0.2), lower=0.0, upper=0.6)
    obj = assemble("cab", carcass_boxes(), [("door", "door", inward_pred, [box((-0.26, -0.25, 0.02), (0.26, -0.232, 0.39))])])
    obj[0].parts[0].scores = Scores(predictor=0.5)
    scene, coll = scene_of(obj)
    js = check_scene(scene, coll, CheckConfig(include_room=False, resolve_direction=True)).joint("cab", "door")
    d = js.notes["direction"]
    assert d["free_extent_positive"] == pytest.approx(0.6) and d["free_extent_negative"] == pytest.approx(0.6)
    assert d["flipped"] and d["axis"] == [0.0, 0.0, -1.0] and d["inward_positive_m"] > d["inward_negative_m"]
    assert js.flags == ()


def test_penetrating_at_rest():
    sunk = [box(b.bounds[0] + [0, 0.03, 0], b.bounds[1] + [0, 0.03, 0]) for b in door_boxes()]
    obj = assemble("cab", carcass_boxes(), [("door", "door", DOOR_JOINT, sunk)])
    js = run(obj).joint("cab", "door")
    assert "penetrating_at_rest" in js.flags


def test_rotated_object_in_world():
    T = make_transform(np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]), (2.0, 1.0, 0.0))
    rep = run(cabinet(T_world_obj=T))
    assert all(js.flags == () and js.free_fraction == 1.0 for js in rep.joints)
    rep = run(cabinet(drawer=DRAWER_JOINT.with_limits(0.0, 0.9), T_world_obj=T))
    assert "leaves_parent" in rep.joint("cab", "drawer").flags


def test_resolve_direction_of_predicted_joint():
    bad_drawer = Joint("prismatic", axis=(0, 1, 0), origin=(0, 0, 0.6), lower=-0.1, upper=0.25)
    obj = cabinet(drawer=bad_drawer, scores={"drawer": Scores(predictor=0.8)})
    scene, coll = scene_of(obj)
    rep = check_scene(scene, coll, CheckConfig(include_room=False, resolve_direction=True))
    js = rep.joint("cab", "drawer")
    d = js.notes["direction"]
    assert d["flipped"] and d["axis"] == [0.0, -1.0, 0.0] and d["lower"] == 0.0 and d["upper"] == pytest.approx(0.35)
    assert js.flags == () and js.free_fraction == 1.0 and js.upper == pytest.approx(0.35)
    # ground truth is never resolved
    rep = check_scene(*scene_of(cabinet(drawer=bad_drawer)), CheckConfig(include_room=False, resolve_direction=True))
    assert "direction" not in rep.joint("cab", "drawer").notes


def test_small_motion_gets_the_neutral_confidence():
    # a 'button': the drawer pressed 3 mm into the carcass (blocked), below the hulls' resolution
    js = run(cabinet(drawer=Joint("prismatic", axis=(0, 1, 0), origin=(0, 0, 0.6), lower=0.0, upper=0.003))).joint("cab", "drawer")
    assert "small_motion" in js.flags and js.confidence == 0.5 and js.notes["travel_m"] == pytest.approx(0.003)


def test_kind_label_mismatch():
    assert checks.kind_label_mismatch("drawer", "rotational") and checks.kind_label_mismatch("knob", "prismatic")
    assert not checks.kind_label_mismatch("door", "prismatic") and not checks.kind_label_mismatch("other", "rotational")
    assert not checks.kind_label_mismatch("button", "prismatic")
    spin = Joint("revolute", axis=(0, -1, 0), origin=(0.0, -0.3, 0.6), lower=0.0, upper=0.001)
    js = run(cabinet(drawer=spin)).joint("cab", "drawer")
    assert "kind_label_mismatch" in js.flags and "small_motion" in js.flags and js.confidence == 0.25
