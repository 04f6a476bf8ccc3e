"""Loss and cost functions on hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from funart.model.losses import (
    LossWeights,
    axis_loss,
    cardinal_targets,
    class_cost,
    dice_loss,
    mask_iou,
    motion_warmup,
    pairwise_dice_cost,
    pairwise_focal_cost,
    point_to_line_loss,
    sigmoid_focal_loss,
)
from funart.model.targets import sign_free_range


def test_axis_loss_is_sign_invariant():
    a = torch.tensor([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    torch.testing.assert_close(axis_loss(a, a), torch.zeros(3))
    torch.testing.assert_close(axis_loss(a, -a), torch.zeros(3))
    torch.testing.assert_close(axis_loss(a[:1], a[1:2]), torch.ones(1))
    torch.testing.assert_close(axis_loss(a[1:2], a[2:3]), torch.tensor([1 - math.cos(math.pi / 4)]))


def test_point_to_line_is_zero_anywhere_on_the_line():
    p, a = torch.tensor([0.2, -0.1, 0.3]), torch.tensor([0.0, 0.6, 0.8])
    origins = p + torch.tensor([-2.0, 0.0, 0.5, 7.0])[:, None] * a
    d = point_to_line_loss(origins, p.expand(4, 3), a.expand(4, 3))
    assert d.max() < 1e-5
    off = p + 0.3 * torch.tensor([1.0, 0.0, 0.0]) + 5 * a  # 0.3 from the line, perpendicular to it
    torch.testing.assert_close(point_to_line_loss(off[None], p[None], (2 * a)[None]), torch.tensor([0.3]))


def test_dice_on_simple_masks():
    t = torch.tensor([[1.0, 1.0, 0.0, 0.0]])
    big = 30.0
    assert dice_loss(big * (2 * t - 1), t).item() == pytest.approx(0.0, abs=1e-6)
    assert dice_loss(-big * (2 * t - 1), t).item() == pytest.approx(1 - 1 / 5, abs=1e-6)  # 1 - (0 + 1) / (2 + 2 + 1)
    assert dice_loss(torch.zeros(1, 4), t).item() == pytest.approx(1 - (2 * 1 + 1) / (2 + 2 + 1), abs=1e-6)


def test_focal_on_simple_masks():
    logits, t = torch.zeros(1, 2), torch.tensor([[1.0, 0.0]])
    # p = 0.5: ce = ln 2, (1 - p_t)^2 = 1/4, alpha = 0.25 for positives, 0.75 for negatives
    expected = (0.25 * 0.25 * math.log(2) + 0.75 * 0.25 * math.log(2)) / 2
    assert sigmoid_focal_loss(logits, t).item() == pytest.approx(expected, rel=1e-6)
    assert sigmoid_focal_loss(torch.tensor([[20.0, -20.0]]), t).item() < 1e-9


def test_pairwise_costs_equal_per_pair_losses():
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(4, 10, generator=g) * 3
    targets = (torch.rand(3, 10, generator=g) > 0.5).float()
    focal, dice = pairwise_focal_cost(logits, targets), pairwise_dice_cost(logits, targets)
    for k in range(4):
        for j in range(3):
            assert focal[k, j].item() == pytest.approx(sigmoid_focal_loss(logits[k : k + 1], targets[j : j + 1]).item(), rel=1e-5)
            assert dice[k, j].item() == pytest.approx(dice_loss(logits[k : k + 1], targets[j : j + 1]).item(), rel=1e-5)
    cls = class_cost(torch.log(torch.tensor([[0.7, 0.1, 0.1, 0.1]])), torch.tensor([0, 3]))
    torch.testing.assert_close(cls, torch.tensor([[-0.7, -0.1]]))


def test_mask_iou_and_cardinal():
    t = torch.tensor([[1.0, 1.0, 0.0, 0.0]])
    assert mask_iou(torch.tensor([[1.0, -1.0, 1.0, -1.0]]), t).item() == pytest.approx(1 / 3)
    assert cardinal_targets(torch.tensor([[0.1, -0.9, 0.3], [0.0, 0.0, -1.0], [0.8, 0.6, 0.0]])).tolist() == [1, 2, 0]


def test_sign_free_range_and_warmup():
    centre, half = sign_free_range(np.array([[-1.5, 0.0], [0.0, 1.5], [-0.2, 0.4], [np.nan, np.nan]]))
    np.testing.assert_allclose(centre[:3], [0.75, 0.75, 0.1])
    np.testing.assert_allclose(half[:3], [0.75, 0.75, 0.3])
    assert np.isnan(centre[3])
    assert motion_warmup(0, 5) == 0 and motion_warmup(2.5, 5) == 0.5 and motion_warmup(9, 5) == 1 and motion_warmup(0, 0) == 1


def test_loss_weights_are_the_seeds():
    from funart.model.losses import LossWeights as W
    assert (W().cls, W().score_unmatched, W().origin_parts) == (1.0, True, "movable")
    w = LossWeights()
    assert (w.mask_focal, w.dice, w.score, w.axis, w.cardinal, w.origin, w.range, w.no_part) == (5, 2, 0.5, 2, 0.5, 1, 1, 0.1)
