"""Hand-computed cases for every rule of the Articulate3D protocol and the range metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from funart.errors import InputError
from funart.eval import (
    ROTATION,
    TRANSLATION,
    EvalScene,
    GTInstance,
    MatchLists,
    average_precision,
    evaluate,
    match_scene,
    write_report,
)
from funart.eval.metrics import articulation_table, interactable_table, motion_range_metrics, segmentation_table

Z = np.array([0.0, 0.0, 1.0])


def _scene(gt_labels, gts, masks, scores, classes, origins=None, axes=None, **kw):
    K = len(scores)
    return EvalScene(
        name=kw.pop("name", "s"),
        gt_labels=np.asarray(gt_labels),
        gt_instances=gts,
        pred_masks=np.asarray(masks, dtype=bool).reshape(K, -1),
        pred_scores=np.asarray(scores, float),
        pred_classes=np.asarray(classes),
        pred_origins=np.zeros((K, 3)) if origins is None else np.asarray(origins, float),
        pred_axes=np.tile(Z, (K, 1)) if axes is None else np.asarray(axes, float),
        **kw,
    )


DOOR = {1001: GTInstance(ROTATION, np.zeros(3), Z, span=np.pi / 2)}
LABELS = [1001, 1001, 1001, 1001, 0, 0, 0, 0]
TP_MASK = [1, 1, 1, 1, 0, 0, 0, 0]


def test_one_fp_ranked_above_one_tp_gives_quarter():
    lists = MatchLists(y_true=[1.0, 0.0], y_score=[0.5, 0.9], num_gt=1, num_pred=2)
    assert average_precision(lists) == pytest.approx(0.25)


def test_one_fp_above_tp_end_to_end():
    # the FP lies on a translation GT: not void, so it is a rotation false positive.
    gts = {**DOOR, 2001: GTInstance(TRANSLATION, np.zeros(3), Z)}
    labels = [1001, 1001, 1001, 1001, 2001, 2001, 2001, 2001]
    s = _scene(labels, gts, [TP_MASK, [0, 0, 0, 0, 1, 1, 1, 1]], [0.5, 0.9], [ROTATION, ROTATION])
    table = segmentation_table([s])
    assert table["rotation"]["AP50"] == pytest.approx(0.25)
    assert table["translation"]["AP50"] == 0.0  # GT but no prediction of that class
    assert table["mean"]["AP50"] == pytest.approx(0.125)


def test_perfect_prediction_gives_one_and_missing_class_is_nan():
    s = _scene(LABELS, DOOR, [TP_MASK], [0.7], [ROTATION])
    table = segmentation_table([s])
    assert table["rotation"]["AP"] == pytest.approx(1.0)
    assert math.isnan(table["translation"]["AP"])
    assert table["mean"]["AP"] == pytest.approx(1.0)  # nanmean drops the class without GT


def test_prediction_on_void_costs_nothing():
    s = _scene(LABELS, DOOR, [TP_MASK, [0, 0, 0, 0, 1, 1, 1, 1]], [0.5, 0.9], [ROTATION, ROTATION])
    assert segmentation_table([s])["rotation"]["AP50"] == pytest.approx(1.0)


def test_mostly_void_threshold_is_strict_fraction_over_tau():
    # the FP has 2 of 4 points on void: exactly tau = 0.5 is NOT "more than tau": it counts as FP
    gts = {**DOOR, 1002: GTInstance(ROTATION, np.zeros(3), Z)}
    labels = [1001, 1001, 1001, 1001, 1002, 1002, 0, 0]
    fp = [0, 0, 0, 0, 1, 1, 1, 1]  # IoU with 1002 = 2/4 = 0.5, not > 0.5
    s = _scene(labels, gts, [TP_MASK, fp], [0.5, 0.9], [ROTATION, ROTATION])
    lists = match_scene(s.gt_labels, [1001, 1002], s.pred_masks, s.pred_scores, 0.5)
    assert lists.y_true == [1.0, 0.0] and lists.hard_false_negatives == 1


def test_duplicate_match_is_fp_with_lower_score_and_gt_keeps_max():
    s = _scene(LABELS, DOOR, [TP_MASK, TP_MASK], [0.5, 0.9], [ROTATION, ROTATION])
    lists = match_scene(s.gt_labels, [1001], s.pred_masks, s.pred_scores, 0.5)
    assert lists.y_true == [1.0, 0.0]
    assert lists.y_score == [0.9, 0.5]
    assert average_precision(lists) == pytest.approx(1.0)


def test_iou_must_exceed_tau_strictly():
    half = [1, 1, 0, 0, 0, 0, 0, 0]  # IoU = 2/4 = 0.5
    s = _scene(LABELS, DOOR, [half], [0.9], [ROTATION])
    table = segmentation_table([s])
    assert table["rotation"]["AP50"] == 0.0
    assert table["rotation"]["AP25"] == pytest.approx(1.0)


def test_hard_false_negative_halves_recall():
    gts = {**DOOR, 1002: GTInstance(ROTATION, np.zeros(3), Z)}
    labels = [1001, 1001, 1001, 1001, 1002, 1002, 1002, 1002]
    s = _scene(labels, gts, [TP_MASK], [0.9], [ROTATION])
    assert segmentation_table([s])["rotation"]["AP50"] == pytest.approx(0.5)


def test_matching_is_per_class():
    s = _scene(LABELS, DOOR, [TP_MASK], [0.9], [TRANSLATION])
    table = segmentation_table([s])
    assert table["rotation"]["AP50"] == 0.0  # the GT has no rotation prediction
    assert table["translation"]["AP50"] != table["translation"]["AP50"]  # NaN: no translation GT


def test_pooling_over_scenes():
    s1 = _scene(LABELS, DOOR, [TP_MASK], [0.5], [ROTATION], name="a")
    gts = {**DOOR, 2001: GTInstance(TRANSLATION, np.zeros(3), Z)}
    s2 = _scene([1001] * 4 + [2001] * 4, gts, [[0, 0, 0, 0, 1, 1, 1, 1]], [0.9], [ROTATION], name="b")
    # pooled: TP 0.5 (scene a), FP 0.9 (scene b), hard FN (scene b's door)
    lists = MatchLists(y_true=[1.0, 0.0], y_score=[0.5, 0.9], hard_false_negatives=1, num_gt=2, num_pred=2)
    assert segmentation_table([s1, s2])["rotation"]["AP50"] == pytest.approx(average_precision(lists))


def _artic(origin, axis, gt_cls=ROTATION):
    gts = {1001: GTInstance(gt_cls, np.array([1.0, 0.0, 0.0]), Z)}
    return _scene(LABELS, gts, [TP_MASK], [0.9], [gt_cls], origins=[origin], axes=[axis])


def test_flipped_axis_passes_axis_test():
    t = articulation_table([_artic([1.0, 0, 0], -Z)])
    assert t["AP50 +axis"]["rotation"] == pytest.approx(1.0)


def test_axis_beyond_15_degrees_fails():
    tilt = np.array([np.sin(np.radians(16)), 0, np.cos(np.radians(16))])
    ok = np.array([np.sin(np.radians(14)), 0, np.cos(np.radians(14))])
    assert articulation_table([_artic([1.0, 0, 0], tilt)])["AP50 +axis"]["rotation"] == 0.0
    assert articulation_table([_artic([1.0, 0, 0], ok)])["AP50 +axis"]["rotation"] == pytest.approx(1.0)


def test_origin_shifted_along_hinge_passes_origin_but_not_point():
    t = articulation_table([_artic([1.0, 0.0, 0.8], Z)])  # 0.8 m along the hinge line
    assert t["AP50 +origin"]["rotation"] == pytest.approx(1.0)
    assert t["AP50 +origin+axis (standard)"]["rotation"] == pytest.approx(1.0)
    assert t["AP50 +origin+axis (point)"]["rotation"] == 0.0


def test_origin_off_the_line_fails_origin():
    t = articulation_table([_artic([1.3, 0.0, 0.0], Z)])
    assert t["AP50 +origin"]["rotation"] == 0.0
    assert t["AP50 +axis"]["rotation"] == pytest.approx(1.0)


def test_prismatic_origin_is_ignored_except_point_variant():
    t = articulation_table([_artic([5.0, 5.0, 5.0], Z, gt_cls=TRANSLATION)])
    assert t["AP50 +origin"]["translation"] == pytest.approx(1.0)
    assert t["AP50 +origin+axis (standard)"]["translation"] == pytest.approx(1.0)
    assert t["AP50 +origin+axis (point)"]["translation"] == 0.0


def test_interactables_grouped_per_movable_parent():
    gts = {1001: GTInstance(ROTATION, np.zeros(3), Z), 1002: GTInstance(ROTATION, np.zeros(3), Z)}
    labels = [1001, 1001, 1001, 1001, 1002, 1002, 1002, 1002]
    gt_inter = [1001, 1001, 0, 0, 0, 0, 1002, 1002]  # a handle on each door
    inter_masks = [[1, 1, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 0, 1]]  # second only half right
    s = _scene(
        labels,
        gts,
        [[1, 1, 1, 1, 0, 0, 0, 0], [0, 0, 0, 0, 1, 1, 1, 1]],
        [0.9, 0.8],
        [ROTATION, ROTATION],
        gt_interact=np.array(gt_inter),
        pred_interact_masks=np.array(inter_masks, bool),
    )
    t = interactable_table([s])
    assert t["rotation"]["AP50"] == pytest.approx(0.5)  # one of two interactable instances (IoU 0.5 is not > 0.5)
    assert t["rotation"]["AP25"] == pytest.approx(1.0)
    assert t["hierarchical AP50"]["rotation"] == pytest.approx(1.0)  # IoU >= 0.5 passes the hierarchical test


def test_motion_range_metrics():
    gts = {
        1001: GTInstance(ROTATION, np.zeros(3), Z, span=np.pi / 2),
        1002: GTInstance(TRANSLATION, np.zeros(3), Z, span=0.40),
        1003: GTInstance(TRANSLATION, np.zeros(3), Z, span=0.30),
    }
    labels = [1001] * 3 + [1002] * 3 + [1003] * 2
    masks = [[1, 1, 1, 0, 0, 0, 0, 0], [0, 0, 0, 1, 1, 1, 0, 0]]
    s = _scene(labels, gts, masks, [0.9, 0.9], [ROTATION, TRANSLATION], pred_spans=np.array([np.pi / 2 + np.radians(10), 0.55]))
    m = motion_range_metrics([s])
    assert (m.num_gt, m.num_matched, m.num_correct) == (3, 2, 1)
    assert m.all_part_recall == pytest.approx(1 / 3) and m.matched_accuracy == pytest.approx(0.5)
    assert m.median_error["rotation_deg"] == pytest.approx(10.0)
    assert m.median_error["translation_m"] == pytest.approx(0.15)


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(pred_masks=np.ones((1, 5), bool)), "expected \\(K, 8\\)"),
        (dict(pred_classes=np.array([3])), "unknown class ids 3, expected"),
        (dict(pred_axes=np.array([[np.nan, 0, 1]])), "pred_axes"),
        (dict(pred_origins=np.array([[0, 0, np.inf]])), "pred_origins"),
        (dict(gt_labels=np.array([1001] * 4 + [77] * 4)), "instance ids 77 have no entry"),
        (dict(gt_instances={1001: GTInstance(5, np.zeros(3), Z)}), "unknown class id 5"),
    ],
)
def test_inconsistent_inputs_are_rejected_with_scene_and_field(change, match):
    base = dict(
        name="kitchen_7",
        gt_labels=np.array(LABELS),
        gt_instances=DOOR,
        pred_masks=np.array([TP_MASK], bool),
        pred_scores=np.array([0.9]),
        pred_classes=np.array([ROTATION]),
        pred_origins=np.zeros((1, 3)),
        pred_axes=Z[None],
    )
    base.update(change)
    with pytest.raises(InputError, match="kitchen_7") as info:
        EvalScene(**base)
    assert info.match(match)


def test_report_writes_json_and_markdown(tmp_path):
    s = _scene(LABELS, DOOR, [TP_MASK], [0.7], [ROTATION], category="cabinet")
    report = evaluate([s], setting="GT objects")
    js, md = write_report(report, tmp_path / "eval")
    assert '"AP50"' in js.read_text() and "NaN" not in js.read_text()
    text = md.read_text()
    assert "Movable-part segmentation" in text and "| rotation | 100.0 | 100.0 | 100.0 |" in text


def test_empty_prediction_masks_are_skipped():
    s = _scene(LABELS, DOOR, [TP_MASK, [0] * 8], [0.5, 0.9], [ROTATION, TRANSLATION])
    table = segmentation_table([s])
    assert table["rotation"]["AP50"] == pytest.approx(1.0)
    assert table["translation"]["AP50"] != table["translation"]["AP50"]  # still NaN: no GT, empty pred ignored


def test_hierarchical_interactable_ignores_movable_iou():
    gts = {1001: GTInstance(ROTATION, np.zeros(3), Z)}
    gt_inter = np.array([1001, 1001, 0, 0, 0, 0, 0, 0])
    low_iou_mask = [1, 1, 0, 0, 0, 0, 1, 1]  # movable IoU 2/6, but the handle is exactly right
    s = _scene(LABELS, gts, [low_iou_mask], [0.9], [ROTATION], gt_interact=gt_inter, pred_interact_masks=np.array([[1, 1, 0, 0, 0, 0, 0, 0]], bool))
    t = interactable_table([s])
    assert t["hierarchical AP50"]["rotation"] == pytest.approx(1.0)
    assert segmentation_table([s])["rotation"]["AP50"] == 0.0


def test_markdown_prints_range_errors_in_degrees_and_metres():
    gts = {1001: GTInstance(ROTATION, np.zeros(3), Z, span=np.pi / 2)}
    s = _scene(LABELS, gts, [TP_MASK], [0.9], [ROTATION], pred_spans=np.array([np.pi / 2 + np.radians(4.1)]))
    text = evaluate([s]).markdown()
    assert "| 4.1 | - |" in text  # 4.1 degrees, not 410


def test_true_positive_predictions_follow_the_matching():
    """Per-prediction TP flags (the labels of a score calibration): the first matching
    prediction in order takes the GT, a duplicate does not, nor a wrong axis under +axis."""
    from funart.eval.metrics import true_positive_predictions

    X = np.array([1.0, 0.0, 0.0])
    s = _scene(LABELS, DOOR, [TP_MASK, TP_MASK, [1, 1, 1, 0, 0, 0, 0, 0]], [0.9, 0.8, 0.7], [ROTATION] * 3)
    np.testing.assert_array_equal(true_positive_predictions(s), [True, False, False])
    wrong_first = _scene(LABELS, DOOR, [TP_MASK, TP_MASK], [0.9, 0.8], [ROTATION] * 2, axes=[X, Z])
    np.testing.assert_array_equal(true_positive_predictions(wrong_first), [True, False])  # the mask alone
    np.testing.assert_array_equal(true_positive_predictions(wrong_first, criterion="+axis"), [False, True])
    other_class = _scene(LABELS, DOOR, [TP_MASK], [0.9], [TRANSLATION])
    np.testing.assert_array_equal(true_positive_predictions(other_class), [False])
