"""Corruptions of ground-truth joints and the separation of correct from corrupted joints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from funart.scene import Joint
from funart.sim_check.calibration import corrupt_joint, fit_fusion, joint_cases
from funart.sim_check.confidence import roc_auc
from funart.sim_check.runner import CheckConfig

from helpers import DOOR_JOINT, DRAWER_JOINT, cabinet, door_boxes, drawer_boxes, scene_of

import trimesh


def test_corruptions():
    rng = np.random.default_rng(0)
    door_mesh = trimesh.util.concatenate(door_boxes())
    j = corrupt_joint(DOOR_JOINT, door_mesh, "axis_rot90", rng)
    assert abs(np.dot(j.axis, DOOR_JOINT.axis)) < 1e-9 and j.origin == DOOR_JOINT.origin
    j = corrupt_joint(DOOR_JOINT, door_mesh, "origin_wrong_edge", rng)
    c = door_mesh.bounds.mean(0)
    assert j.origin[0] == pytest.approx(2 * c[0] - DOOR_JOINT.origin[0]) and j.origin[2] == pytest.approx(DOOR_JOINT.origin[2])
    j = corrupt_joint(DOOR_JOINT, door_mesh, "range_flipped", rng)
    assert j.limits == (-math.pi / 2, 0.0)
    assert corrupt_joint(DOOR_JOINT, door_mesh, "prismatic_to_revolute", rng) is None
    drawer_mesh = trimesh.util.concatenate(drawer_boxes())
    j = corrupt_joint(DRAWER_JOINT, drawer_mesh, "prismatic_to_revolute", rng)
    assert j.type == "revolute" and j.axis == DRAWER_JOINT.axis and j.limits == (0.0, math.pi / 2)
    assert corrupt_joint(DRAWER_JOINT, drawer_mesh, "origin_wrong_edge", rng) is None
    assert corrupt_joint(Joint("continuous"), None, "range_flipped", rng) is None
    with pytest.raises(Exception, match="unknown corruption"):
        corrupt_joint(DOOR_JOINT, door_mesh, "teleport", rng)


def test_correct_joints_outscore_corrupted_ones():
    obj, res = cabinet()
    scene, coll = scene_of((obj, res))
    cases = joint_cases(obj, coll, CheckConfig(include_room=False))
    variants = {(c.part, c.variant) for c in cases}
    assert ("door", "gt") in variants and ("drawer", "prismatic_to_revolute") in variants
    assert len(cases) == 2 + 3 + 3  # door: 3 corruptions apply, drawer: 3
    gt = [c.confidence for c in cases if c.label == 1]
    bad = [c.confidence for c in cases if c.label == 0]
    assert min(gt) > 0.9 and max(bad) < 0.5  # the door spinning in its own plane is free: only axis_far_from_part catches it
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
                parts = [replace(p, joint=corrupt_joint(p.joint, None, "axis_rot90", rng)) for p in parts]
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
