"""Corruptions of ground-truth joints and the separation of correct from corrupted joints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from funart.scene import Joint
from funart.sim_check.calibration import corrupt_joint, fit_fusion, joint_cases
from funart.sim_check.confidence import roc_auc
from funart.sim_check.runner import CheckConfig

from helpers import DOOR_JOINT, DRAWER_JOINT, cabinet, scene_of


def test_corruptions():
    from funart.sim_check.calibration import CORRUPTIONS, perpendiculars
    from funart.sim_check.plausibility import PartGeometry

    rng = np.random.default_rng(0)
    obj, _ = cabinet()
    door, drawer = PartGeometry.of(obj, "door"), PartGeometry.of(obj, "drawer")
    a = corrupt_joint(DOOR_JOINT, door, "axis_rot90_a", rng)
    b = corrupt_joint(DOOR_JOINT, door, "axis_rot90_b", rng)
    assert abs(np.dot(a.axis, DOOR_JOINT.axis)) < 1e-9 and abs(np.dot(b.axis, DOOR_JOINT.axis)) < 1e-9 and abs(np.dot(a.axis, b.axis)) < 1e-9
    assert a.origin == DOOR_JOINT.origin and set(map(tuple, perpendiculars(np.array([0.0, 0.0, -1.0])))) == {(1.0, 0.0, 0.0), (0.0, 1.0, 0.0)}
    j = corrupt_joint(DOOR_JOINT, door, "origin_wrong_edge", rng)
    c = 0.5 * (door.part.min(0) + door.part.max(0))
    assert j.origin[0] == pytest.approx(2 * c[0] - DOOR_JOINT.origin[0], abs=1e-3) and j.origin[2] == pytest.approx(DOOR_JOINT.origin[2])
    j = corrupt_joint(DOOR_JOINT, door, "origin_shifted", rng)
    assert j.origin[2] == pytest.approx(DOOR_JOINT.origin[2]) and 0.1 < np.linalg.norm(np.subtract(j.origin, DOOR_JOINT.origin)) < 0.4
    assert corrupt_joint(DOOR_JOINT, door, "range_reversed", rng).limits == (-math.pi / 2, 0.0)
    assert corrupt_joint(DOOR_JOINT, door, "range_beyond", rng).limits == pytest.approx((0.0, 1.9 * math.pi))
    assert corrupt_joint(DRAWER_JOINT, drawer, "range_beyond", rng).upper == pytest.approx(0.35 + np.ptp(drawer.part[:, 1]))
    j = corrupt_joint(DOOR_JOINT, door, "revolute_to_prismatic_axis", rng)
    assert j.type == "prismatic" and j.axis == pytest.approx((0.0, 0.0, -1.0)) and j.upper == pytest.approx(0.3 * np.ptp(door.part[:, 2]))
    j = corrupt_joint(DOOR_JOINT, door, "revolute_to_prismatic_normal", rng)
    assert j.type == "prismatic" and j.axis == pytest.approx(tuple(door.normal)) and door.normal[1] == pytest.approx(-1.0)
    assert corrupt_joint(DOOR_JOINT, door, "prismatic_to_revolute", rng) is None
    j = corrupt_joint(DRAWER_JOINT, drawer, "prismatic_to_revolute", rng)
    assert j.type == "revolute" and j.axis == DRAWER_JOINT.axis and j.limits == (0.0, math.pi / 2)
    j = corrupt_joint(DRAWER_JOINT, drawer, "prismatic_to_hinge", rng)
    assert j.type == "revolute" and abs(j.axis[2]) == 1.0 and j.origin[1] == pytest.approx(drawer.part[:, 1].min(), abs=1e-3)
    assert corrupt_joint(DRAWER_JOINT, drawer, "origin_wrong_edge", rng) is None
    assert corrupt_joint(Joint("continuous"), None, "range_reversed", rng) is None
    # without geometry only the corruptions that need none apply
    assert [k for k in CORRUPTIONS if corrupt_joint(DOOR_JOINT, None, k, rng) is not None] == ["axis_rot90_a", "axis_rot90_b", "range_reversed", "range_beyond"]
    with pytest.raises(Exception, match="unknown corruption"):
        corrupt_joint(DOOR_JOINT, door, "teleport", rng)


def test_correct_joints_outscore_corrupted_ones():
    obj, res = cabinet()
    scene, coll = scene_of((obj, res))
    cases = joint_cases(obj, coll, CheckConfig(include_room=False))
    variants = {(c.part, c.variant) for c in cases}
    assert ("door", "gt") in variants and ("drawer", "prismatic_to_revolute") in variants
    assert len(cases) == 2 + 8 + 6  # door: 8 corruptions apply, drawer: 6
    gt = [c.confidence for c in cases if c.label == 1]
    bad = [c.confidence for c in cases if c.label == 0]
    assert min(gt) > 0.9 and max(bad) < 0.5
    by = {(c.part, c.variant): c for c in cases}
    # touch nothing: the door sliding along its hinge, the door spinning in its own plane
    assert {"does_not_clear_opening", "against_prior"} <= set(by["door", "revolute_to_prismatic_axis"].flags)
    assert "against_prior" in by["door", "axis_rot90_b"].flags
    assert roc_auc([c.confidence for c in cases], [c.label for c in cases]) == 1.0
    model = fit_fusion(cases)
    assert model.b > 0 and model.info["n"] == len(cases)
    assert model.fuse(0.5, max(gt)) > model.fuse(0.5, min(bad))


def test_prediction_cases_are_labelled_by_the_protocol_and_fit_the_two_feature_fusion():
    """GT joints written as a prediction are true positives; the same masks with the axis turned
    90 deg are not (the protocol's +origin+axis criterion); fit_fusion then fits logistic2."""
    from dataclasses import replace

    from funart.baselines.oracle import oracle_prediction
    from funart.export.collision import FAST_CONFIG
    from funart.ovoxel import transfer_labels
    from funart.procgen import generate_object
    from funart.scene import Scores
    from funart.train.fusion import prediction_cases

    gt = generate_object("base_cabinet", 0, name="cab")
    rng = np.random.default_rng(0)

    class Oracle:
        """A method (funart.pipeline.methods protocol) writing the GT object passed as ``gt``."""

        name = "oracle"

        def __init__(self, score: float, turn: bool = False):
            self.score, self.turn = score, turn

        def predict(self, ov, name, category, T_world_obj=None, surface="auto", gt=None):
            pred = oracle_prediction(gt, ov, transfer_labels(ov, gt, 2 * ov.voxel_size_m))
            parts = [replace(p, scores=Scores(predictor=self.score)) for p in pred.parts]
            if self.turn:
                parts = [replace(p, joint=corrupt_joint(p.joint, None, "axis_rot90_a", rng)) for p in parts]
            return replace(pred, parts=parts)

    right = prediction_cases([gt], Oracle(0.8), resolution=32, collision_config=FAST_CONFIG)
    wrong = prediction_cases([gt], Oracle(0.6, turn=True), resolution=32, collision_config=FAST_CONFIG)
    assert len(right) == len(wrong) == len(gt.movable_parts)
    assert all(c.label == 1 and c.predictor == 0.8 and c.variant == "prediction" for c in right)
    assert all(c.label == 0 and c.predictor == 0.6 for c in wrong)
    model = fit_fusion(right + wrong)
    assert model.kind == "logistic2" and model.info["auc_predictor"] == 1.0 and model.info["n"] == 2 * len(right)


def test_fit_fusion_on_the_shipped_predictors_labelled_predictions(tmp_path, capsys):
    """funart train fusion --predictions end to end: the shipped predictor on unseen procedural seeds."""
    from funart.cli import main
    from funart.pipeline import DEFAULT_WEIGHTS
    from funart.sim_check.confidence import load_fusion

    if not DEFAULT_WEIGHTS.is_file():
        pytest.skip("no shipped predictor weights")
    out = tmp_path / "fusion.json"
    assert main(["train", "fusion", "--predictions", "--smoke", "--categories", "base_cabinet", "wardrobe", "--out", str(out)]) == 0
    model = load_fusion(out)
    assert model.kind == "logistic2" and model.info["seeds"] == [12] and model.info["cases"] == "predictions"
    assert 0 < model.info["n_correct"] < model.info["n"]
    with pytest.raises(SystemExit):
        main(["train", "fusion", "--predictions", "--criterion", "+bogus"])
    capsys.readouterr()
