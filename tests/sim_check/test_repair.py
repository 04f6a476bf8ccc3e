"""Simulation-backed joint repair (``funart.sim_check.repair``) on a hand-made cabinet swept on
its O-Voxel cells: a door hinged on the wrong edge and a drawer read as a flap are repaired, a
right joint is kept, and the pipeline call leaves predictions alone without it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from funart.errors import SimCheckError
from funart.scene import Joint, SceneGraph, Scores
from funart.sim_check.repair import AS_PREDICTED, Outcome, RepairConfig, decide, hypotheses, repair_object
from funart.sim_check.runner import CheckConfig

from helpers import D, DOOR_JOINT, DRAWER_JOINT, GAP, T, W, assemble, box, carcass_boxes, door_boxes, drawer_boxes

CHECK = CheckConfig(include_room=False, resolve_direction=True, engine="cells")
FRONT_Y = -D / 2 - GAP - T  # the door's and drawer's front face
WRONG_EDGE = Joint("revolute", (0.0, 0.0, 1.0), (W / 2 - GAP, FRONT_Y, 0.2), 0.0, math.pi / 2, "base")
DRAWER_AS_FLAP = Joint("revolute", (1.0, 0.0, 0.0), (0.0, FRONT_Y, 0.4), 0.0, math.pi / 2, "base")


@pytest.fixture(scope="module")
def cabinet():
    """The test cabinet (door below, drawer above) with a post standing 0.32 m in front of the
    door's right edge: a door hinged on the right swings into it, one hinged on the left (the
    ground truth) clears it. Its GT parts as a mask-only prediction on its O-Voxel (R = 64)."""
    from funart.baselines.oracle import oracle_prediction
    from funart.eval.convert import gt_object_ovoxel
    from funart.export.voxels import ObjectVoxels
    from funart.ovoxel import transfer_labels

    post = box((0.26, FRONT_Y - 0.36, 0.0), (0.30, FRONT_Y - 0.32, 0.4))
    gt, _ = assemble("cab", carcass_boxes() + [post], [("door", "door", DOOR_JOINT, door_boxes()), ("drawer", "drawer", DRAWER_JOINT, drawer_boxes())])
    ov = gt_object_ovoxel(gt, 64)
    pred = oracle_prediction(gt, ov, transfer_labels(ov, gt, 2 * ov.voxel_size_m))
    pred = replace(pred, parts=[replace(p, scores=Scores(predictor=0.6)) for p in pred.parts])
    return pred, ObjectVoxels.from_ovoxel(ov), ov


def _with(pred, name: str, joint: Joint, label: str | None = None):
    return replace(pred, parts=[replace(p, joint=joint, label=label or p.label, extras={}) if p.name == name else replace(p, extras={})
                                for p in pred.parts])


def _repair(obj, voxels):
    from funart.sim_check.cells import CellWorld

    world = CellWorld.build(SceneGraph("s", [obj]), {obj.name: voxels}, CHECK.cells)
    return {d.part: d for d in repair_object(world, obj, CHECK)}


def test_right_joints_are_kept(cabinet):
    pred, voxels, _ = cabinet
    obj = _with(pred, "door", DOOR_JOINT)
    decisions = _repair(obj, voxels)
    assert set(decisions) == {"door", "drawer"}
    for name, d in decisions.items():
        assert not d.repaired and d.chosen.hypothesis.name == AS_PREDICTED, (name, d.why)
        assert obj.part(name).joint == pred.part(name).joint
        record = obj.part(name).extras["repair"]
        assert record["repaired"] is False and record["chosen"] == AS_PREDICTED
        # every alternative is recorded with why it lost
        assert len(record["hypotheses"]) >= 4 and set(record["lost"]) == {h["name"] for h in record["hypotheses"][1:]}


def test_a_door_hinged_on_the_wrong_edge_is_repaired(cabinet):
    pred, voxels, _ = cabinet
    obj = _with(pred, "door", WRONG_EDGE)
    d = _repair(obj, voxels)["door"]
    assert d.repaired, d.why
    assert "collides_in_range" in d.outcomes[0].flags
    door = obj.part("door")
    assert door.label == "door" and door.joint.type == "revolute"
    assert abs(door.joint.axis[2]) == pytest.approx(1.0)
    assert door.joint.origin[0] == pytest.approx(DOOR_JOINT.origin[0], abs=2 * voxels.voxel_size_m)  # the left edge
    assert door.joint.lower == 0.0 and door.joint.upper == pytest.approx(math.pi / 2)
    assert door.extras["repair"]["repaired"] and "beats the predicted joint" in door.extras["repair"]["why"]
    assert "door_edge_b0" not in door.extras["repair"]["lost"]  # the predicted edge is not swept twice


def test_a_drawer_read_as_a_flap_is_repaired(cabinet):
    pred, voxels, _ = cabinet
    obj = _with(pred, "drawer", DRAWER_AS_FLAP, "flap")
    d = _repair(obj, voxels)["drawer"]
    assert d.repaired and d.chosen.hypothesis.name == "drawer_front", d.why
    drawer = obj.part("drawer")
    assert drawer.label == "drawer" and drawer.joint.type == "prismatic"
    assert drawer.joint.axis[1] == pytest.approx(-1.0)  # pulled out of the front, direction resolved
    assert not _repair(obj, voxels)["drawer"].repaired  # repairing again keeps the repaired joint


def test_hypotheses_cover_edges_and_the_front_normal(cabinet):
    pred, voxels, _ = cabinet
    from funart.sim_check.cells import CellObject

    obj = _with(pred, "door", WRONG_EDGE)
    co = CellObject.from_voxels(obj, voxels)
    hyps = hypotheses(obj.part("door"), co.points(["door"]), co.points(["base"]), np.array([0.0, -1.0, 0.0]), co.h)
    names = [h.name for h in hyps]
    # b = n x up: on a front facing -y, b0 is the right edge (x max), b1 the left
    assert names[0] == AS_PREDICTED and {"door_edge_b1", "flap_edge_a0", "flap_edge_a1", "drawer_front"} <= set(names)
    assert "door_edge_b0" not in names  # the predicted right edge
    flap = next(h for h in hyps if h.name == "flap_edge_a0")
    assert flap.label == "flap" and abs(flap.joint.axis[0]) == pytest.approx(1.0) and flap.joint.origin[2] < 0.05
    lid = hypotheses(obj.part("door"), co.points(["door"]), co.points(["base"]), np.array([0.0, 0.0, 1.0]), co.h)
    assert {h.label for h in lid[1:]} == {"lid"}  # a front facing up: no drawer


def test_decide_keeps_the_prediction_on_ties_and_bad_input():
    j = Joint("revolute", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 0.0, 1.0, "base")
    from funart.sim_check.repair import Hypothesis

    base = Outcome(Hypothesis(AS_PREDICTED, j, "door"), 0.5, 0.9, 0.8)
    alt = Outcome(Hypothesis("flap_edge_a0", j, "flap"), 0.1, 0.9, 0.8)
    assert not decide("o", "p", [base, alt]).repaired
    better = Outcome(Hypothesis("flap_edge_a0", j, "flap"), 0.1, 1.0, 0.85)
    assert decide("o", "p", [base, better]).repaired
    assert not decide("o", "p", [base, better], RepairConfig(min_gain=0.1)).repaired
    # tied alternatives: the one keeping the predicted label wins, whatever the order
    door = Outcome(Hypothesis("door_edge_b1", j, "door"), 0.1, 1.0, 0.85)
    assert decide("o", "p", [base, better, door]).chosen is door
    with pytest.raises(SimCheckError, match="first outcome must be the predicted joint"):
        decide("o", "p", [alt, base])
    with pytest.raises(SimCheckError, match="min_gain"):
        RepairConfig(min_gain=1.5)


def test_pipeline_repair_only_touches_predictions(cabinet):
    """``funart.pipeline.verification.repair`` on ObjectPredictions: predicted parts only."""
    from funart.pipeline.predict import ObjectPrediction
    from funart.pipeline.verification import repair, repair_line

    pred, _, ov = cabinet
    obj = _with(pred, "door", WRONG_EDGE)
    decisions = repair([ObjectPrediction(obj, ov)])
    assert repair_line(decisions) == "1 of 2 predicted joints repaired"
    assert obj.extras["repair"] == {"judged": 2, "repaired": 1}
    truth = _with(pred, "door", WRONG_EDGE)
    truth = replace(truth, parts=[replace(p, scores=None) for p in truth.parts])
    assert repair([ObjectPrediction(truth, ov)]) == [] and truth.part("door").joint == WRONG_EDGE
