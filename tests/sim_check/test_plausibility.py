"""Geometric plausibility (funart.sim_check.plausibility) and the motion prior (priors) on hand-made parts."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from funart.errors import ConfigError
from funart.geometry import make_transform
from funart.scene import Joint
from funart.sim_check import plausibility as P
from funart.sim_check.priors import MotionPrior, load_prior

import helpers
from helpers import DOOR_HINGE, DOOR_JOINT, DRAWER_JOINT, assemble, cabinet, carcass_boxes


@pytest.fixture(scope="module")
def cab():
    obj, _ = cabinet()
    return obj, P.PartGeometry.of(obj, "door"), P.PartGeometry.of(obj, "drawer")


def test_exposure_normal_and_motion_classes(cab):
    obj, door, drawer = cab
    assert len(door.normals) == 1 and door.normal == pytest.approx([0.0, -1.0, 0.0], abs=1e-6)  # the open front
    assert drawer.normal == pytest.approx([0.0, -1.0, 0.0], abs=1e-6)
    assert P.motion_classes(DOOR_JOINT, door) == ("hinge_vertical",)
    assert P.motion_classes(DRAWER_JOINT, drawer) == ("pull",)
    middle = (0.0, -0.27, 0.2)
    assert P.motion_class(Joint("revolute", (0, -1, 0), middle, 0, 1.0), door) == "spin"  # turning in its own plane
    assert P.motion_class(Joint("revolute", (1, 0, 0), middle, 0, 1.0), door) == "pivot"  # an in-plane axis through it
    assert P.motion_class(Joint("revolute", (1, 0, 0), (0.0, -0.27, 0.4), 0, 1.0), door) == "hinge_horizontal"  # a flap
    assert P.motion_class(Joint("prismatic", (0, 0, 1), DOOR_HINGE, 0, 0.2), door) == "slide_vertical"
    assert P.motion_class(Joint("prismatic", (1, 0, 0), DOOR_HINGE, 0, 0.2), door) == "slide_horizontal"
    assert P.motion_class(Joint("fixed"), door) == "fixed"
    assert P.PartGeometry.of(obj, "door", points={"base": np.zeros((0, 3)), "door": np.zeros((2, 3)), "drawer": np.zeros((0, 3))}) is None


def test_inward_depth_and_opening(cab):
    _, door, drawer = cab
    assert P.inward_depth(door, DOOR_JOINT) == pytest.approx(0.0, abs=1e-9)
    # the same hinge turning the other way swings the free edge into the carcass
    inward = Joint("revolute", (0, 0, 1), DOOR_HINGE, 0.0, 1.2)
    assert P.inward_depth(door, inward) > 0.4
    assert P.inward_depth(drawer, DRAWER_JOINT.with_limits(-0.35, 0.0)) == pytest.approx(0.35, abs=0.01)  # pushed in
    assert P.opening_cleared(door, DOOR_JOINT)[0] and P.opening_cleared(drawer, DRAWER_JOINT)[0]
    # sliding along the hinge by a third of its height uncovers less than half of the opening
    cleared, detail = P.opening_cleared(door, Joint("prismatic", (0, 0, -1), DOOR_HINGE, 0.0, 0.11))
    assert not cleared and detail["normal0"]["footprint_cells"] > 100
    assert not P.opening_cleared(door, Joint("revolute", (0, -1, 0), (0.0, -0.27, 0.2), 0, 0.2))[0]


def test_attachment_gap_catches_a_hinge_off_the_seam(cab):
    _, door, drawer = cab
    rest, gap = P.attachment_gap(door, DOOR_JOINT)
    assert gap - rest < 0.021  # the hinge (on the door's front face) stays a door's thickness off the carcass
    assert P.attachment_gap(drawer, DRAWER_JOINT)[1] - P.attachment_gap(drawer, DRAWER_JOINT)[0] < 0.01  # slides along it
    hinge = np.asarray(DOOR_HINGE)
    for offset in ((0.0, -0.1, 0.0), (-0.1, 0.0, 0.0)):  # 10 cm in front of the carcass; 10 cm past the door's edge
        shifted = Joint("revolute", DOOR_JOINT.axis, tuple(hinge + offset), DOOR_JOINT.lower, DOOR_JOINT.upper)
        rest, gap = P.attachment_gap(door, shifted)
        assert gap - rest > 0.08  # swings the whole door away from the carcass, though it touches nothing
    out = Joint("prismatic", (0, -1, 0), DOOR_HINGE, 0.0, 0.4)  # a door pulled straight out like a drawer
    assert P.attachment_gap(door, out)[1] > 0.3


def test_round_parts_spin_about_their_centre():
    knob = trimesh.creation.cylinder(radius=0.02, height=0.02, transform=make_transform(
        np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]), (0.0, -0.26, 0.2)))
    good = Joint("continuous", (0, -1, 0), (0.0, -0.26, 0.2))
    off = Joint("continuous", (0, -1, 0), (0.015, -0.26, 0.2))
    obj, _ = assemble("k", carcass_boxes(), [("knob", "knob", good, [knob])])
    g = P.PartGeometry.of(obj, "knob")
    assert P.is_round(g, good) and P.motion_class(good, g) == "spin"
    assert P.spin_offset(g, good)[0] == pytest.approx(0.0, abs=1e-3) and P.spin_offset(g, off)[0] == pytest.approx(0.015, abs=1e-3)
    slab = P.PartGeometry.of(*[cabinet()[0], "door"])
    assert not P.is_round(slab, Joint("revolute", (0, -1, 0), (0.0, -0.27, 0.2), 0, 1.0))


def test_body_points_are_deterministic():
    obj, _ = cabinet()
    a, b = P.body_points(obj, "door"), P.body_points(obj, "door")
    assert np.array_equal(a, b) and P.MIN_SAMPLES <= len(a) <= P.MAX_SAMPLES + 8
    assert P.body_points(obj, "base", spacing_m=0.05).shape[1] == 3


# ---- the motion prior -------------------------------------------------------------------------
def test_prior_backs_off_from_category_to_label_to_overall():
    prior = MotionPrior.fit([("cabinet", "door", "hinge_vertical")] * 8 + [("cabinet", "drawer", "pull")] * 6
                            + [("oven", "door", "hinge_horizontal")] * 4)
    p = prior.probability
    assert p("hinge_vertical", "door", "cabinet") > 0.7 and p("pull", "door", "cabinet") < 0.05
    assert p("hinge_horizontal", "door", "oven") > p("hinge_vertical", "door", "oven")
    # an unseen category falls back on the label, an unseen label on the classes overall
    assert p("hinge_vertical", "door", "wardrobe") == pytest.approx(p("hinge_vertical", "door"))
    assert p("pull", "lamp") == pytest.approx((6 + 1) / (18 + len(P.MOTION_CLASSES)))
    assert prior.best(("pull", "hinge_vertical"), "door", "cabinet")[0] == "hinge_vertical"
    with pytest.raises(ConfigError, match="unknown motion class"):
        p("teleport", "door")


def test_prior_round_trip_and_bad_files(tmp_path):
    prior = MotionPrior.fit([("cabinet", "door", "hinge_vertical")] * 3, info={"objects": 1})
    prior.save(tmp_path / "p.json")
    back = load_prior(tmp_path / "p.json")
    assert back.by_category == prior.by_category and back.info == {"objects": 1}
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match=r"bad.json: not valid JSON"):
        load_prior(tmp_path / "bad.json")
    (tmp_path / "cls.json").write_text('{"by_label": {"door": {"wobble": 3}}}')
    with pytest.raises(ConfigError, match=r"by_label\[door\]: unknown motion classes wobble,"):
        load_prior(tmp_path / "cls.json")
    with pytest.raises(ConfigError, match=r"missing.json: missing \(motion prior\)"):
        load_prior(tmp_path / "missing.json")
    with pytest.raises(ConfigError, match="smoothing"):
        MotionPrior(smoothing=0.0)


def test_shipped_prior_knows_how_doors_and_drawers_move():
    prior = load_prior()
    assert prior.info.get("partnet") == "all outside pm-val"
    assert prior.probability("hinge_vertical", "door") > 0.5 and prior.probability("pull", "door") < 0.02
    assert prior.probability("pull", "drawer") > 0.8 and prior.probability("hinge_vertical", "drawer") < 0.02
    assert prior.probability("spin", "door") < 0.02


def _open_door_cabinet(lower: float, upper: float):
    """The helpers' cabinet with its door posed open by 90 deg at rest (as PartNet-Mobility poses
    some doors) and a joint whose range [lower, upper] is about that pose."""
    opened = DOOR_JOINT.motion(math.pi / 2)
    door = [b.copy().apply_transform(opened) for b in helpers.door_boxes()]
    joint = Joint("revolute", DOOR_JOINT.axis, DOOR_JOINT.origin, lower, upper)
    obj, _ = assemble("cab", carcass_boxes(), [("door", "door", joint, door)])
    return obj, joint


def test_a_door_open_at_rest_is_judged_from_where_it_closes(cab):
    _, door, _ = cab
    assert P.closed_value(door, DOOR_JOINT) == 0.0  # closed at rest: judged as it stands
    obj, joint = _open_door_cabinet(-math.pi / 2, 0.0)
    geometry = P.PartGeometry.of(obj, "door")
    assert P.closed_value(geometry, joint) == pytest.approx(-math.pi / 2)
    closed = geometry.moved_to(joint, -math.pi / 2)
    assert closed.part == pytest.approx(door.part, abs=1e-9) and closed.normal == pytest.approx([0.0, -1.0, 0.0], abs=1e-6)
    # the same door whose range does not reach the closed pose keeps its rest pose
    obj, joint = _open_door_cabinet(0.0, math.pi / 2)
    assert P.closed_value(P.PartGeometry.of(obj, "door"), joint) == 0.0


def test_the_open_door_passes_its_checks_and_a_wrong_one_does_not():
    from dataclasses import replace

    from funart.scene import Scores
    from funart.sim_check.verdict import CheckConfig, plausibility_flags

    obj, joint = _open_door_cabinet(-math.pi / 2, 0.0)
    geometry = P.PartGeometry.of(obj, "door")
    notes: dict = {}
    assert plausibility_flags(joint, obj.part("door"), obj, geometry, CheckConfig(), load_prior(), notes) == []
    assert notes["closed_at"] == pytest.approx(-math.pi / 2)
    predicted = replace(obj.part("door"), scores=Scores(predictor=0.9))  # a prediction stands as observed
    notes = {}
    assert "opens_into_parent" in plausibility_flags(joint, predicted, obj, geometry, CheckConfig(), load_prior(), notes)
    assert "closed_at" not in notes
    slide = Joint("prismatic", (0.0, 0.0, 1.0), DOOR_JOINT.origin, -0.2, 0.0)  # never closes: judged at rest
    notes = {}
    flags = plausibility_flags(slide, obj.part("door"), obj, geometry, CheckConfig(), load_prior(), notes)
    assert "closed_at" not in notes and flags
