"""Simulation-backed joint repair (``funart.sim_check.repair``) on a hand-made cabinet swept on
its O-Voxel cells: a door hinged on the wrong edge and a drawer read as a flap with a handle mid-front are repaired (without the handle it is kept), a
right joint is kept, a handle on the wrong side vetoes an alternative, the decision does not
depend on the fusion's weights, and the pipeline call leaves predictions alone without it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from funart.errors import SimCheckError
from funart.geometry import make_transform
from funart.scene import FunctionalElement, Joint, SceneGraph, Scores
from funart.sim_check.repair import AS_PREDICTED, Evidence, Hypothesis, Outcome, RepairConfig, decide, hypotheses, repair_object
from funart.sim_check.runner import CheckConfig

from helpers import D, DOOR_JOINT, DRAWER_JOINT, GAP, T, W, assemble, box, carcass_boxes, door_boxes, drawer_boxes

CHECK = CheckConfig(include_room=False, resolve_direction=True, engine="cells")
FRONT_Y = -D / 2 - GAP - T  # the door's and drawer's front face
WRONG_EDGE = Joint("revolute", (0.0, 0.0, 1.0), (W / 2 - GAP, FRONT_Y, 0.2), 0.0, math.pi, "base")
"""hinged on the right edge and opening flat against the front: the post blocks it at ~82 deg, under half its range"""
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


def _with(pred, name: str, joint: Joint, label: str | None = None, handle_x: float | None = None, handle_z: float = 0.2):
    """``pred`` with part ``name`` given ``joint`` (and label), and a handle FIE at
    (``handle_x``, ``handle_z``) on its front when ``handle_x`` is given."""
    def fies(p):
        if p.name != name or handle_x is None:
            return []
        T = make_transform(translation=(handle_x, FRONT_Y - 0.01, handle_z))
        return [FunctionalElement(f"{name}_handle0", "handle", T_obj_fie=T, scores=Scores(predictor=0.5))]
    return replace(pred, parts=[replace(p, joint=joint, label=label or p.label, extras={}, fies=fies(p)) if p.name == name
                                else replace(p, extras={}) for p in pred.parts])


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
    assert door.joint.lower == 0.0 and door.joint.upper == pytest.approx(math.pi)  # the predicted span kept
    assert door.extras["repair"]["repaired"] and "judges the predicted joint wrong" in door.extras["repair"]["why"]
    assert "door_edge_b0" not in door.extras["repair"]["lost"]  # the predicted edge is not swept twice
    chosen = next(h for h in door.extras["repair"]["hypotheses"] if h["name"] == "door_edge_b1")
    assert chosen["evidence"]["shared_edge"] >= 0.5 and chosen["evidence"]["handle"] is None


def test_the_handle_picks_the_hinge_and_vetoes_the_wrong_one(cabinet):
    """The door blocked on its right hinge with its handle near the right edge: the left hinge
    is repaired in (the handle sits opposite it) and the free bottom flap loses to the handle; with the
    handle near the left edge instead, the only free hinge would sit at the handle, so the
    prediction is kept though the simulation judges it wrong."""
    pred, voxels, _ = cabinet
    obj = _with(pred, "door", WRONG_EDGE, handle_x=W / 2 - 0.05)
    d = _repair(obj, voxels)["door"]
    assert d.repaired and d.chosen.hypothesis.name == "door_edge_b1", d.why
    assert d.chosen.evidence.handle_ok and d.chosen.evidence.handle > 0.8
    assert "against the handle" in d.lost["flap_edge_a0"]  # free, but its handle would sit mid-height
    obj = _with(pred, "door", WRONG_EDGE, handle_x=-W / 2 + 0.05)
    d = _repair(obj, voxels)["door"]
    assert not d.repaired and "no alternative is verified and fits" in d.why, d.why
    assert "against the handle" in d.lost["door_edge_b1"]
    assert obj.part("door").joint == WRONG_EDGE


def test_a_drawer_read_as_a_flap_is_repaired(cabinet):
    pred, voxels, _ = cabinet
    obj = _with(pred, "drawer", DRAWER_AS_FLAP, "flap")
    d = _repair(obj, voxels)["drawer"]  # no handle: nothing but the sweep says it slides
    assert not d.repaired and "changes the kind of motion" in d.lost["drawer_front"], d.lost
    obj = _with(pred, "drawer", DRAWER_AS_FLAP, "flap", handle_x=0.0, handle_z=0.6)  # a handle mid-front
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


def test_decide_needs_a_wrong_prediction_and_a_verified_alternative():
    j = Joint("revolute", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 0.0, 1.0, "base")
    free = Evidence(None, None, 1.0)
    alt = Outcome(Hypothesis("flap_edge_a0", j, "flap"), 1.0, (), free)
    # the simulation does not judge the prediction wrong: a freer alternative does not replace it
    assert not decide("o", "p", [Outcome(Hypothesis(AS_PREDICTED, j, "door"), 0.6, (), free), alt]).repaired
    wrong = Outcome(Hypothesis(AS_PREDICTED, j, "door"), 0.2, ("collides_in_range",), free)
    assert decide("o", "p", [wrong, alt]).chosen is alt
    assert not decide("o", "p", [wrong, alt], RepairConfig(wrong_below=0.1, verified_at=0.2)).repaired
    # a flag alone is not "wrong": the confidence prices it in (a door blocked late in its range)
    assert not decide("o", "p", [replace(wrong, confidence=0.6), alt]).repaired
    # not verified: a flag, a low confidence, a hinge off the parent, the handle on its side
    slide = Outcome(Hypothesis("drawer_front", replace(j, type="prismatic"), "drawer"), 1.0, (), Evidence())
    assert "changes the kind of motion" in decide("o", "p", [wrong, slide]).lost["drawer_front"]
    assert decide("o", "p", [wrong, replace(slide, evidence=Evidence(0.05, True, None))]).repaired
    for bad, reason in ((replace(alt, flags=("against_prior",)), "flags against_prior"),
                        (replace(alt, confidence=0.6), "confidence 0.600 < 0.7"),
                        (replace(alt, evidence=Evidence(None, None, 0.2)), "not on an edge shared"),
                        (replace(alt, evidence=Evidence(0.3, False, 1.0)), "against the handle")):
        d = decide("o", "p", [wrong, bad])
        assert not d.repaired and reason in d.lost["flap_edge_a0"], d.lost
    # tied alternatives: the one keeping the predicted label wins, whatever the order
    door = Outcome(Hypothesis("door_edge_b1", j, "door"), 1.0, (), free)
    assert decide("o", "p", [wrong, alt, door]).chosen is door
    assert decide("o", "p", [wrong, door, alt]).chosen is door
    with pytest.raises(SimCheckError, match="first outcome must be the predicted joint"):
        decide("o", "p", [alt, wrong])
    with pytest.raises(SimCheckError, match="verified_at"):
        RepairConfig(verified_at=1.5)
    with pytest.raises(SimCheckError, match="below wrong_below"):
        RepairConfig(wrong_below=0.6, verified_at=0.5)


def test_the_decision_ignores_the_fusion_weights(cabinet, tmp_path, monkeypatch):
    """A fusion that gives the simulation no weight (the kind a refit on predictions gives)
    leaves the repair's decisions as they are."""
    import json

    from funart.sim_check import confidence

    pred, voxels, _ = cabinet
    before = _repair(_with(pred, "door", WRONG_EDGE), voxels)["door"]
    f = tmp_path / "fusion.json"
    f.write_text(json.dumps({"kind": "logistic2", "w": [-1.0, 1.0, 0.0], "a": 0.0, "b": 1.0, "prior_logit": 0.0, "info": {}}))
    monkeypatch.setattr(confidence, "FUSION_FILE", f)
    after = _repair(_with(pred, "door", WRONG_EDGE), voxels)["door"]
    assert before.repaired and after.to_dict() == before.to_dict()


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


def test_evidence_reads_the_handle_side_and_the_seam(cabinet):
    from scipy.spatial import cKDTree

    from funart.sim_check.cells import CellObject
    from funart.sim_check.repair import evidence

    pred, voxels, _ = cabinet
    co = CellObject.from_voxels(pred, voxels)
    cells, tree, n = co.points(["door"]), cKDTree(co.points(["base"])), np.array([0.0, -1.0, 0.0])
    handle = np.array([[W / 2 - 0.05, FRONT_Y - 0.01, 0.2]])  # near the right edge
    left = evidence(DOOR_JOINT, cells, n, co.h, handle, tree)
    right = evidence(WRONG_EDGE, cells, n, co.h, handle, tree)
    assert left.handle > 0.8 and left.handle_ok and right.handle < 0.2 and right.handle_ok is False
    assert left.shared_edge >= 0.5 and right.shared_edge >= 0.5  # the carcass walls behind both edges
    afloat = replace(DOOR_JOINT, origin=(DOOR_JOINT.origin[0], FRONT_Y - 0.3, 0.2))  # 0.3 m in front of everything
    assert evidence(afloat, cells, n, co.h, handle, tree).shared_edge == 0.0
    assert evidence(DOOR_JOINT, cells, n, co.h, np.zeros((0, 3)), tree).handle is None
    drawer = evidence(DRAWER_JOINT, co.points(["drawer"]), n, co.h, np.array([[0.0, FRONT_Y - 0.01, 0.6]]), tree)
    assert drawer.handle < 0.05 and drawer.handle_ok and drawer.shared_edge is None
    assert evidence(DRAWER_JOINT, co.points(["drawer"]), n, co.h, handle, tree).handle_ok is False
