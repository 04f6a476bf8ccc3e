"""The training criterion: Hungarian matching per stage, then named loss terms.

Terms (weights in ``LossWeights``, unweighted values reported):
cls: cross-entropy over all queries (unmatched -> "none", class weight ``no_part``);
mask_focal, dice: per matched pair, averaged over matched pairs;
score: (sigmoid(score logit) - target)^2 over every query, the target the IoU of the binarised
matched mask and 0 for unmatched queries (the seed's; ``score_unmatched = False``: matched pairs only);
axis (1 - |cos|), cardinal (3-way CE): matched movable parts;
origin: distance of the predicted origin to the GT axis line, matched movable parts (the seed's;
``origin_parts = "rotational"``: rotational ones only);
range: |centre error| + |half-width error|, matched parts with limits;
label: fine-label CE, matched instances with a known label.
The motion terms (axis, cardinal, origin, range) are scaled by the warm-up factor. With
``aux`` the same losses are added for every earlier decoder stage, each matched on its own.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch
import torch.nn.functional as F

from funart.model.config import NO_PART, PRISMATIC, ROTATIONAL
from funart.model.losses import (
    LossWeights,
    axis_loss,
    cardinal_targets,
    dice_loss,
    mask_iou,
    point_to_line_loss,
    sigmoid_focal_loss,
)
from funart.model.matcher import HungarianMatcher, Match
from funart.model.outputs import PredictorOutput, StageOutput
from funart.model.targets import ObjectTargets


@dataclass
class LossTerms:
    """Unweighted loss terms (scalar tensors) of one stage."""

    cls: torch.Tensor
    mask_focal: torch.Tensor
    dice: torch.Tensor
    score: torch.Tensor
    axis: torch.Tensor
    cardinal: torch.Tensor
    origin: torch.Tensor
    range: torch.Tensor
    label: torch.Tensor

    def weighted_sum(self, weights: LossWeights, motion_scale: float = 1.0) -> torch.Tensor:
        total = 0.0
        for f in fields(self):
            scale = motion_scale if f.name in weights.motion_terms else 1.0
            total = total + getattr(weights, f.name) * scale * getattr(self, f.name)
        return total  # type: ignore[return-value]

    def as_floats(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name).detach()) for f in fields(self)}


@dataclass
class CriterionOutput:
    """total: the weighted sum over all stages (what is back-propagated); final: the last stage's
    unweighted terms; stage_totals: weighted total per stage, first to last; matches: final stage."""

    total: torch.Tensor
    final: LossTerms
    stage_totals: tuple[float, ...]
    matches: list[Match]

    def as_floats(self) -> dict[str, float]:
        return {"total": float(self.total.detach()), **self.final.as_floats()}


def _safe_mean(values: torch.Tensor, count: int) -> torch.Tensor:
    return values.sum() / max(count, 1)


class Criterion:
    def __init__(self, weights: LossWeights | None = None):
        self.weights = weights or LossWeights()
        self.matcher = HungarianMatcher(self.weights)

    def stage_losses(self, stage: StageOutput, targets: list[ObjectTargets], matches: list[Match]) -> LossTerms:
        w = self.weights
        B, K, C = stage.class_logits.shape
        device = stage.class_logits.device
        target_classes = torch.full((B, K), NO_PART, dtype=torch.long, device=device)
        b_idx, q_idx, tgt_parts = [], [], []
        for b, (m, tgt) in enumerate(zip(matches, targets)):
            q = torch.as_tensor(m.query, device=device)
            t = torch.as_tensor(m.target, device=device)
            target_classes[b, q] = tgt.classes[t]
            b_idx.append(torch.full_like(q, b))
            q_idx.append(q)
            tgt_parts.append((tgt, t))
        class_weight = torch.ones(C, device=device)
        class_weight[NO_PART] = w.no_part
        cls = F.cross_entropy(stage.class_logits.float().transpose(1, 2), target_classes, weight=class_weight,
                              label_smoothing=w.cls_label_smoothing)  # [B, C, K] vs [B, K]

        bi, qi = torch.cat(b_idx), torch.cat(q_idx)
        cat = lambda name: torch.cat([getattr(tgt, name)[t] for tgt, t in tgt_parts])  # noqa: E731
        t_masks, t_classes = cat("masks").float(), cat("classes")
        t_axis, t_origin = cat("axis"), cat("origin")
        t_centre, t_half, t_has_range, t_labels = cat("range_centre"), cat("range_half_width"), cat("has_range"), cat("labels")
        M = int(bi.numel())

        src_masks = stage.mask_logits[bi, qi].float()  # [M, N]
        mask_focal = _safe_mean(sigmoid_focal_loss(src_masks, t_masks, w.focal_alpha, w.focal_gamma), M)
        dice = _safe_mean(dice_loss(src_masks, t_masks), M)
        iou = mask_iou(src_masks.detach(), t_masks)
        if w.score_unmatched:  # every query; unmatched ones target 0
            score_target = torch.zeros(B, K, device=device)
            score_target[bi, qi] = iou
            score = ((torch.sigmoid(stage.score_logits.float()) - score_target) ** 2).mean()
        else:
            score = _safe_mean((torch.sigmoid(stage.score_logits[bi, qi].float()) - iou) ** 2, M)

        movable = (t_classes == ROTATIONAL) | (t_classes == PRISMATIC)
        n_mov = int(movable.sum())
        p_axis = stage.axis[bi, qi][movable]
        axis = _safe_mean(axis_loss(p_axis, t_axis[movable]), n_mov)
        cardinal = F.cross_entropy(stage.cardinal_logits[bi, qi][movable].float(), cardinal_targets(t_axis[movable]), reduction="sum") / max(n_mov, 1)

        has_origin = t_classes == ROTATIONAL if w.origin_parts == "rotational" else movable
        origin = _safe_mean(point_to_line_loss(stage.origin[bi, qi][has_origin], t_origin[has_origin], t_axis[has_origin]),
                            int(has_origin.sum()))
        hr = t_has_range
        range_err = (stage.range_centre[bi, qi][hr] - t_centre[hr]).abs() + (stage.range_half_width[bi, qi][hr] - t_half[hr]).abs()
        range_loss = _safe_mean(range_err, int(hr.sum()))

        known = t_labels >= 0
        label = F.cross_entropy(stage.label_logits[bi, qi][known].float(), t_labels[known], reduction="sum") / max(int(known.sum()), 1)
        return LossTerms(cls, mask_focal, dice, score, axis, cardinal, origin, range_loss, label)

    def __call__(self, output: PredictorOutput, targets: list[ObjectTargets], motion_scale: float = 1.0) -> CriterionOutput:
        if len(targets) != output.final.class_logits.shape[0]:
            raise ValueError(f"criterion: {len(targets)} targets for a batch of {output.final.class_logits.shape[0]}")
        stages = output.stages if self.weights.aux else (output.final,)
        total, totals = 0.0, []
        final_terms, final_matches = None, []
        for stage in stages:
            matches = self.matcher(stage, targets)
            terms = self.stage_losses(stage, targets, matches)
            stage_total = terms.weighted_sum(self.weights, motion_scale)
            total = total + stage_total
            totals.append(float(stage_total.detach()))
            final_terms, final_matches = terms, matches
        return CriterionOutput(total, final_terms, tuple(totals), final_matches)  # type: ignore[arg-type]
