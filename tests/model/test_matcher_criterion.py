"""Hungarian matcher and criterion on hand-made cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from funart.errors import ConfigError
from funart.model.config import FINE_LABELS, FUNCTIONAL, NO_PART, PRISMATIC, ROTATIONAL
from funart.model.criterion import Criterion
from funart.model.losses import LossWeights
from funart.model.matcher import HungarianMatcher
from funart.model.outputs import PredictorOutput

from .helpers import make_stage, make_targets

BIG = 12.0


def _onehot_logits(classes, K):
    logits = torch.zeros(1, K, 4)
    for k, c in enumerate(classes):
        logits[0, k, c] = 5.0
    return logits


def test_matcher_recovers_the_permutation_by_masks():
    gt = np.array([[1, 1, 0, 0, 0, 0], [0, 0, 1, 1, 0, 0], [0, 0, 0, 0, 1, 1]], bool)
    tgt = make_targets(gt, [ROTATIONAL, PRISMATIC, FUNCTIONAL])
    # query 0 predicts instance 2's mask, query 1 nothing useful, query 2 instance 0, query 3 instance 1
    masks = torch.full((1, 4, 6), -BIG)
    for q, g in ((0, 2), (2, 0), (3, 1)):
        masks[0, q, gt[g]] = BIG
    stage = make_stage(_onehot_logits([FUNCTIONAL, NO_PART, ROTATIONAL, PRISMATIC], 4), masks)
    (m,) = HungarianMatcher()(stage, [tgt])
    assert dict(zip(m.target.tolist(), m.query.tolist())) == {0: 2, 1: 3, 2: 0}


def test_matcher_uses_the_class_when_masks_tie():
    gt = np.array([[1, 1, 0, 0]], bool)
    tgt = make_targets(gt, [PRISMATIC])
    masks = torch.full((1, 2, 4), -BIG)
    masks[0, :, :2] = BIG  # both queries predict the right mask
    stage = make_stage(_onehot_logits([ROTATIONAL, PRISMATIC], 2), masks)
    (m,) = HungarianMatcher()(stage, [tgt])
    assert m.query.tolist() == [1] and m.target.tolist() == [0]


def test_matcher_with_no_instances():
    stage = make_stage(torch.zeros(1, 3, 4), torch.zeros(1, 3, 5))
    (m,) = HungarianMatcher()(stage, [make_targets(np.zeros((0, 5), bool), np.zeros(0, int))])
    assert len(m.query) == 0


def _criterion_case():
    gt = np.array([[1, 1, 1, 0, 0, 0]], bool)
    tgt = make_targets(gt, [ROTATIONAL], axis=[[0, 0, 1]], origin=[[0.1, 0.2, 0.0]], limits=[[-1.2, 0.0]], labels=[0])
    masks = torch.full((1, 2, 6), -BIG)
    masks[0, 0, :3] = BIG
    return gt, tgt, masks


def test_criterion_perfect_prediction_has_zero_motion_and_mask_losses():
    _, tgt, masks = _criterion_case()
    label_logits = torch.full((1, 2, len(FINE_LABELS)), -20.0)
    label_logits[0, :, 0] = 20.0  # GT label index 0
    stage = make_stage(
        _onehot_logits([ROTATIONAL, NO_PART], 2) * 4,
        masks,
        axis=torch.tensor([[[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]]),  # the sign does not matter
        origin=torch.tensor([[[0.1, 0.2, 5.0], [0.0, 0.0, 0.0]]]),  # anywhere on the axis line
        range_centre=torch.tensor([[0.6, 0.0]]),
        range_half_width=torch.tensor([[0.6, 0.0]]),
        score_logits=torch.tensor([[BIG, -BIG]]),  # the unmatched query scores 0
        cardinal_logits=torch.tensor([[[-20.0, -20.0, 20.0], [0.0, 0.0, 0.0]]]),
        label_logits=label_logits,
    )
    out = Criterion()(PredictorOutput(stage, (), torch.zeros(1, 6, 3)), [tgt])
    t = out.final.as_floats()
    for name in ("mask_focal", "dice", "score", "axis", "cardinal", "origin", "range", "label"):
        assert t[name] == pytest.approx(0.0, abs=1e-4), name
    assert t["cls"] < 1e-3


def test_class_loss_uses_the_no_part_weight():
    _, tgt, masks = _criterion_case()
    logits = torch.tensor([[[1.0, 0.5, 0.0, 0.2], [0.3, 0.1, 0.4, 0.9]]])
    out = Criterion(LossWeights(no_part=0.1))(PredictorOutput(make_stage(logits, masks), (), torch.zeros(1, 6, 3)), [tgt])
    ce = -F.log_softmax(logits[0], -1)
    expected = (1.0 * ce[0, ROTATIONAL] + 0.1 * ce[1, NO_PART]) / (1.0 + 0.1)  # query 0 matched, query 1 -> none
    assert out.final.cls.item() == pytest.approx(expected.item(), rel=1e-5)
    out1 = Criterion(LossWeights(no_part=1.0))(PredictorOutput(make_stage(logits, masks), (), torch.zeros(1, 6, 3)), [tgt])
    assert out1.final.cls.item() == pytest.approx(((ce[0, ROTATIONAL] + ce[1, NO_PART]) / 2).item(), rel=1e-5)


def test_motion_terms_follow_the_warmup_and_stages_add_up():
    _, tgt, masks = _criterion_case()
    stage = make_stage(_onehot_logits([ROTATIONAL, NO_PART], 2), masks, axis=torch.tensor([[[1.0, 0, 0], [1.0, 0, 0]]]))
    w = LossWeights()
    crit = Criterion(w)
    full = crit(PredictorOutput(stage, (), torch.zeros(1, 6, 3)), [tgt], motion_scale=1.0)
    none = crit(PredictorOutput(stage, (), torch.zeros(1, 6, 3)), [tgt], motion_scale=0.0)
    terms = full.final
    motion = w.axis * terms.axis + w.cardinal * terms.cardinal + w.origin * terms.origin + w.range * terms.range
    assert terms.axis.item() == pytest.approx(1.0)  # perpendicular axis
    assert (full.total - none.total).item() == pytest.approx(motion.item(), rel=1e-5)
    two = crit(PredictorOutput(stage, (stage,), torch.zeros(1, 6, 3)), [tgt])
    assert two.total.item() == pytest.approx(2 * full.total.item(), rel=1e-6)
    assert len(two.stage_totals) == 2
    no_aux = Criterion(LossWeights(aux=False))(PredictorOutput(stage, (stage,), torch.zeros(1, 6, 3)), [tgt])
    assert no_aux.total.item() == pytest.approx(full.total.item(), rel=1e-6)


def test_score_target_is_the_matched_iou():
    gt = np.array([[1, 1, 1, 1, 0, 0]], bool)
    tgt = make_targets(gt, [PRISMATIC], axis=[[0, -1, 0]], limits=[[0.0, 0.3]])
    masks = torch.full((1, 1, 6), -BIG)
    masks[0, 0, :2] = BIG  # IoU 0.5
    stage = make_stage(_onehot_logits([PRISMATIC], 1), masks, score_logits=torch.tensor([[0.0]]), axis=torch.tensor([[[0.0, 1.0, 0.0]]]))
    out = Criterion(LossWeights(origin_parts="rotational"))(PredictorOutput(stage, (), torch.zeros(1, 6, 3)), [tgt])
    assert out.final.score.item() == pytest.approx(0.0, abs=1e-6)  # sigmoid(0) = 0.5 = IoU
    assert out.final.origin.item() == 0.0  # prismatic, origin_parts "rotational": no origin loss
    assert out.final.range.item() == pytest.approx(0.15 + 0.15)  # |0 - 0.15| + |0 - 0.15|
    assert out.final.axis.item() == pytest.approx(0.0, abs=1e-6)
    assert math.isfinite(out.total.item())


def test_score_loss_on_unmatched_queries_targets_zero():
    gt = np.array([[1, 1, 1, 1, 0, 0]], bool)
    tgt = make_targets(gt, [PRISMATIC], axis=[[0, 1, 0]], limits=[[0.0, 0.3]])
    masks = torch.full((1, 2, 6), -BIG)
    masks[0, 0, :2] = BIG  # query 0 matched, IoU 0.5; query 1 unmatched
    score_logits = torch.tensor([[0.0, math.log(0.3 / 0.7)]])  # sigmoid: 0.5, 0.3
    stage = make_stage(_onehot_logits([PRISMATIC, NO_PART], 2), masks, score_logits=score_logits, axis=torch.tensor([[[0.0, 1.0, 0.0]] * 2]))
    matched = Criterion(LossWeights(score_unmatched=False))(PredictorOutput(stage, (), torch.zeros(1, 6, 3)), [tgt])
    assert matched.final.score.item() == pytest.approx(0.0, abs=1e-6)  # the unmatched query is not trained
    both = Criterion(LossWeights(score_unmatched=True))(PredictorOutput(stage, (), torch.zeros(1, 6, 3)), [tgt])
    assert both.final.score.item() == pytest.approx((0.0 + 0.3**2) / 2, rel=1e-5)  # mean over both queries, target 0 for query 1
    with pytest.raises(ConfigError, match="score_unmatched"):
        LossWeights(score_unmatched=1)


def test_origin_loss_covers_prismatic_parts_when_asked():
    gt = np.array([[1, 1, 1, 0, 0, 0]], bool)
    tgt = make_targets(gt, [PRISMATIC], axis=[[1, 0, 0]], origin=[[0.0, 0.2, 0.0]], limits=[[0.0, 0.3]])
    masks = torch.full((1, 1, 6), -BIG)
    masks[0, 0, :3] = BIG
    stage = make_stage(_onehot_logits([PRISMATIC], 1), masks, axis=torch.tensor([[[1.0, 0.0, 0.0]]]),
                       origin=torch.tensor([[[0.7, 0.2, 0.4]]]))  # 0.4 off the GT axis line, 0.7 along it
    rot_only = Criterion(LossWeights(origin_parts="rotational"))(PredictorOutput(stage, (), torch.zeros(1, 6, 3)), [tgt])
    assert rot_only.final.origin.item() == 0.0
    movable = Criterion(LossWeights(origin_parts="movable"))(PredictorOutput(stage, (), torch.zeros(1, 6, 3)), [tgt])
    assert movable.final.origin.item() == pytest.approx(0.4, rel=1e-5)
    with pytest.raises(ConfigError, match="origin_parts"):
        LossWeights(origin_parts="prismatic")
