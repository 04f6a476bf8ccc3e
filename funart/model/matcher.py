"""Hungarian matching of queries to ground-truth instances (scipy linear_sum_assignment).

Cost (the seed's): w_cls * class cost + w_focal * focal mask cost + w_dice * Dice mask cost, with
the weights from ``LossWeights``. Computed in float32 without gradients.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment

from funart.model.losses import LossWeights, class_cost, pairwise_dice_cost, pairwise_focal_cost
from funart.model.outputs import StageOutput
from funart.model.targets import ObjectTargets


@dataclass(frozen=True)
class Match:
    """query[i] is matched to target[i]; both (M,) int64, M = min(K, G)."""

    query: np.ndarray
    target: np.ndarray


def match_cost(class_logits: torch.Tensor, mask_logits: torch.Tensor, targets: ObjectTargets, weights: LossWeights) -> torch.Tensor:
    """(K, C) class logits, (K, N) mask logits -> (K, G) matching cost."""
    class_logits, mask_logits = class_logits.float(), mask_logits.float()
    masks = targets.masks.to(mask_logits)
    return (
        weights.cls * class_cost(class_logits, targets.classes)
        + weights.mask_focal * pairwise_focal_cost(mask_logits, masks, weights.focal_alpha, weights.focal_gamma)
        + weights.dice * pairwise_dice_cost(mask_logits, masks)
    )


class HungarianMatcher:
    def __init__(self, weights: LossWeights | None = None):
        self.weights = weights or LossWeights()

    @torch.no_grad()
    def __call__(self, stage: StageOutput, targets: list[ObjectTargets]) -> list[Match]:
        """One Match per batch element."""
        out = []
        for b, tgt in enumerate(targets):
            if tgt.num_instances == 0:
                out.append(Match(np.zeros(0, np.int64), np.zeros(0, np.int64)))
                continue
            cost = match_cost(stage.class_logits[b], stage.mask_logits[b], tgt, self.weights).cpu().numpy()
            cost = np.nan_to_num(cost, nan=1e6, posinf=1e6, neginf=-1e6)
            rows, cols = linear_sum_assignment(cost)
            out.append(Match(rows.astype(np.int64), cols.astype(np.int64)))
        return out
