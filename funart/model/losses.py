"""Loss weights (the one place they live) and the loss / matching-cost functions as plain functions.

Per-pair losses take (M, N) logits and (M, N) {0, 1} targets and return (M,); pairwise costs take
(K, N) logits and (G, N) targets and return (K, G), entry [k, g] equal to the per-pair loss of
prediction k against target g.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from funart.errors import ConfigError, shown


@dataclass(frozen=True)
class LossWeights:
    """Weights of the criterion's terms; the matcher uses cls / mask_focal / dice from here too.

    The seed's weights: class 1 (its total loss gives the class cross-entropy weight 1; Mask2Former
    uses 2), mask focal 5, Dice 2, score 0.5 (on every query), axis 2, cardinal 0.5, origin 1
    (every movable part), range 1, and cross-entropy with no-part weight 0.1. Not in the seed
    (our choice): label 0.5 (fine semantic label CE, kept below the class term so that the motion
    class, which decides the joint type, dominates). The class weight is also the matching
    cost's. assets/predictor/MODEL_CARD.md ("Recipe") says where the shipped weights differ.
    """

    cls: float = 1.0
    no_part: float = 0.1
    mask_focal: float = 5.0
    dice: float = 2.0
    score: float = 0.5
    axis: float = 2.0
    cardinal: float = 0.5
    origin: float = 1.0
    range: float = 1.0
    label: float = 0.5
    focal_alpha: float = 0.25
    focal_gamma: float = 2.0
    cls_label_smoothing: float = 0.0
    """label smoothing of the class cross-entropy (0 = the seed). Regularises the class head,
    which overfits on this project's small training set (model card, v3)."""
    aux: bool = True
    """add the same losses on every earlier decoder stage (Mask2Former's deep supervision)."""
    score_unmatched: bool = True
    """train the score (IoU-estimate) head on every query, unmatched ones with target 0, the
    squared error averaged over all queries (the seed's). False: matched queries only, target the
    IoU of their binarised mask, so nothing teaches the head to rank false positives low."""
    origin_parts: str = "movable"
    """which matched parts the origin term covers: "movable" (rotational and prismatic, distance
    to the GT axis line for both: the seed's) or "rotational" (a prismatic joint's origin is any
    point on its line; the protocol's +origin test ignores it)."""

    _FLAGS = ("aux", "score_unmatched")

    def __post_init__(self) -> None:
        for name in self._FLAGS:
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"LossWeights.{name}: expected true or false, got {getattr(self, name)!r}")
        if self.origin_parts not in ("rotational", "movable"):
            raise ConfigError(f"LossWeights.origin_parts: expected 'rotational' or 'movable', got {self.origin_parts!r}")
        for name, value in self.__dict__.items():
            if name in self._FLAGS or name == "origin_parts":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
                raise ConfigError(f"LossWeights.{name}: expected a number >= 0, got {shown(value)}")
        if not self.cls_label_smoothing < 1:
            raise ConfigError(f"LossWeights.cls_label_smoothing: expected a value in [0, 1), got {self.cls_label_smoothing!r}")

    @property
    def motion_terms(self) -> tuple[str, ...]:
        """The terms scaled by the motion warm-up."""
        return ("axis", "cardinal", "origin", "range")


def motion_warmup(epoch: float, warmup_epochs: float) -> float:
    """Linear motion-loss weight ramp 0 -> 1 over the first ``warmup_epochs`` (fractional epochs)."""
    if warmup_epochs <= 0:
        return 1.0
    return float(min(1.0, max(0.0, epoch / warmup_epochs)))


# -- masks ---------------------------------------------------------------------------------------
def sigmoid_focal_loss(logits: torch.Tensor, targets: torch.Tensor, alpha: float = 0.25, gamma: float = 2.0) -> torch.Tensor:
    """(M, N) -> (M,) focal loss (Lin et al.) averaged over the N tokens."""
    p = torch.sigmoid(logits)
    ce = F.binary_cross_entropy_with_logits(logits, targets, reduction="none")
    p_t = p * targets + (1 - p) * (1 - targets)
    loss = ce * (1 - p_t) ** gamma
    if alpha >= 0:
        loss = loss * (alpha * targets + (1 - alpha) * (1 - targets))
    return loss.mean(-1)


def dice_loss(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """(M, N) -> (M,) 1 - (2 |p t| + 1) / (|p| + |t| + 1) with p = sigmoid(logits)."""
    p = torch.sigmoid(logits)
    return 1 - (2 * (p * targets).sum(-1) + 1) / (p.sum(-1) + targets.sum(-1) + 1)


def pairwise_focal_cost(logits: torch.Tensor, targets: torch.Tensor, alpha: float = 0.25, gamma: float = 2.0) -> torch.Tensor:
    """(K, N) logits, (G, N) targets -> (K, G) focal loss of every prediction against every target."""
    N = logits.shape[-1]
    p = torch.sigmoid(logits)
    pos = (1 - p) ** gamma * F.binary_cross_entropy_with_logits(logits, torch.ones_like(logits), reduction="none")
    neg = p**gamma * F.binary_cross_entropy_with_logits(logits, torch.zeros_like(logits), reduction="none")
    if alpha >= 0:
        pos, neg = pos * alpha, neg * (1 - alpha)
    return (pos @ targets.T + neg @ (1 - targets).T) / N  # [K, N] x [N, G] -> [K, G]


def pairwise_dice_cost(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """(K, N) logits, (G, N) targets -> (K, G) Dice loss of every prediction against every target."""
    p = torch.sigmoid(logits)
    numerator = 2 * p @ targets.T  # [K, G]
    denominator = p.sum(-1)[:, None] + targets.sum(-1)[None, :]
    return 1 - (numerator + 1) / (denominator + 1)


def class_cost(class_logits: torch.Tensor, target_classes: torch.Tensor) -> torch.Tensor:
    """(K, C) logits, (G,) classes -> (K, G) = -p_k(class_g) (Mask2Former's class cost)."""
    return -class_logits.softmax(-1)[:, target_classes]


def mask_iou(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """(M, N) logits vs (M, N) {0, 1} targets -> (M,) IoU of the binarised mask (sigmoid > 0.5)."""
    pred = (logits > 0).float()
    inter = (pred * targets).sum(-1)
    union = pred.sum(-1) + targets.sum(-1) - inter
    return torch.where(union > 0, inter / union.clamp_min(1), torch.ones_like(union))


# -- kinematics ----------------------------------------------------------------------------------
def axis_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(M, 3), (M, 3) -> (M,) sign-invariant 1 - |cos(angle)|."""
    cos = (F.normalize(pred, dim=-1, eps=1e-6) * F.normalize(target, dim=-1, eps=1e-6)).sum(-1)
    return 1 - cos.abs()


def point_to_line_loss(origin: torch.Tensor, line_point: torch.Tensor, line_axis: torch.Tensor) -> torch.Tensor:
    """(M, 3) predicted origins -> (M,) distance to the lines through ``line_point`` along ``line_axis``."""
    a = F.normalize(line_axis, dim=-1, eps=1e-6)
    d = origin - line_point
    perp = d - (d * a).sum(-1, keepdim=True) * a
    return torch.sqrt((perp**2).sum(-1) + 1e-12)


def cardinal_targets(axis: torch.Tensor) -> torch.Tensor:
    """(M, 3) axes -> (M,) long index of the component with the largest |value| (x, y, z)."""
    return axis.abs().argmax(-1)
