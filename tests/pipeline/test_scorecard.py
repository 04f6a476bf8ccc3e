"""The demo's scorecard against its ground truth (funart.pipeline.scorecard)."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from funart.pipeline.scorecard import scorecard, scorecard_line
from funart.procgen import generate_scene
from funart.geometry import rotation_about_axis


def _as_prediction(gt):
    pred = copy.deepcopy(gt)
    for obj in pred.objects:
        obj.extras = {**obj.extras, "gt_name": obj.name}
        obj.name = f"object_{obj.name}"
    return pred


def test_a_perfect_prediction_scores_every_part_and_errors_lose_points():
    gt = generate_scene(0, n_objects=3)
    n = sum(len(o.movable_parts) for o in gt.objects)
    assert n > 0
    pred = _as_prediction(gt)
    card = scorecard(gt, pred)
    assert (card["gt_parts"], card["found"], card["axis_right"], card["verified"], card["spurious"]) == (n, n, n, 0, 0)  # not swept: not verified
    obj = next(o for o in pred.objects if o.movable_parts)
    first = obj.movable_parts[0]
    first.extras = {**first.extras, "sim_check": {"confidence": 0.9, "flags": []}}
    assert scorecard(gt, pred)["verified"] == 1
    tilt = rotation_about_axis(np.cross(first.joint.axis, (0.0, 0.0, 1.0) if abs(first.joint.axis[2]) < 0.9 else (1.0, 0.0, 0.0)), np.radians(30))
    first.joint = dataclasses.replace(first.joint, axis=tuple(tilt @ np.asarray(first.joint.axis)))
    card = scorecard(gt, pred)
    assert card["found"] == n and card["axis_right"] == n - 1
    obj.parts.remove(first)
    card = scorecard(gt, pred)
    assert card["found"] == n - 1 and "found" in scorecard_line(card)
    row = next(r for r in card["per_object"] if r["predicted_as"] == [obj.name])
    assert row["found"] == row["gt_parts"] - 1
    obj.extras["gt_name"] = "nothing_there"  # an object matching no GT object: all its parts are spurious
    card = scorecard(gt, pred)
    assert card["spurious"] == len(obj.movable_parts) and card["found"] == n - 1 - len(obj.movable_parts)


def test_two_doors_are_matched_by_their_hinge_lines_not_only_by_their_axes():
    """A double door listed in the other order: the greedy match must pair each GT door with the
    predicted door on its own hinge (parallel axes alone would pair left with right)."""
    gt = generate_scene(0, n_objects=3)
    pred = _as_prediction(gt)
    obj = next(o for o in pred.objects if sum(p.joint.type == "revolute" and abs(p.joint.axis[2]) > 0.9 for p in o.movable_parts) >= 2)
    doors = [p for p in obj.movable_parts if p.joint.type == "revolute" and abs(p.joint.axis[2]) > 0.9]
    others = [p for p in obj.parts if p not in doors]
    obj.parts = others + doors[::-1]  # the right door first
    card = scorecard(gt, pred)
    n = sum(len(o.movable_parts) for o in gt.objects)
    assert card["found"] == n and card["axis_right"] == n
