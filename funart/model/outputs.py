"""Typed outputs of the part decoder (no string-keyed dicts).

All tensors are per batch element b and query k; positions and lengths in the canonical frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class StageOutput:
    """The heads' predictions at one decoder stage (before the first layer, or after a layer).

    class_logits: (B, K, 4) over CLASS_NAMES (rotational, prismatic, functional, none).
    mask_logits: (B, K, N) per surface token (sigmoid > 0.5 = in the part).
    axis: (B, K, 3) unit joint axis (sign-free). origin: (B, K, 3) canonical point on the axis.
    range_centre / range_half_width: (B, K) rad (rotational) or canonical length (prismatic).
    score_logits: (B, K) logit of the estimated mask IoU.
    cardinal_logits: (B, K, 3) which of x / y / z the axis is closest to (training only).
    label_logits: (B, K, len(FINE_LABELS)) fine semantic label.
    """

    class_logits: torch.Tensor
    mask_logits: torch.Tensor
    axis: torch.Tensor
    origin: torch.Tensor
    range_centre: torch.Tensor
    range_half_width: torch.Tensor
    score_logits: torch.Tensor
    cardinal_logits: torch.Tensor
    label_logits: torch.Tensor

    def detach(self) -> "StageOutput":
        return StageOutput(**{k: v.detach() for k, v in self.__dict__.items()})

    def float(self) -> "StageOutput":
        return StageOutput(**{k: v.float() for k, v in self.__dict__.items()})


@dataclass
class PredictorOutput:
    """final: the last decoder layer's predictions; aux: the earlier stages (the prediction from the
    learned queries before layer 0, then after every layer but the last), for auxiliary losses.
    token_pos: (B, N, 3) canonical positions of the surface tokens the masks refer to.
    cross_attention: per decoder layer (B, H, K, N + L) weights when requested, else None.
    attention_blocked: per decoder layer (B, K, N + L) bool masks used, when weights were requested.
    """

    final: StageOutput
    aux: tuple[StageOutput, ...]
    token_pos: torch.Tensor
    cross_attention: tuple[torch.Tensor, ...] | None = None
    attention_blocked: tuple[torch.Tensor, ...] | None = None

    @property
    def stages(self) -> tuple[StageOutput, ...]:
        """Every stage, first to last (the last one is ``final``)."""
        return (*self.aux, self.final)
