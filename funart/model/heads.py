"""Per-query prediction heads (Mask2Former's ``forward_prediction_heads`` plus motion heads).

From a normalised query embedding q (B, K, d), the per-token mask features (B, N, d) and the
token positions (B, N, 3):
- class: Linear -> 4 logits; mask: MLP(q) . mask_features (dot product per token);
- axis: MLP -> 3, normalised (direct regression, sign-free);
- origin: soft-mask-weighted centroid of the token positions (weights = sigmoid(mask logits),
  detached: masks learn from the mask losses only) + a regressed offset (``origin_mode``
  "absolute", an ablation: the regressed point alone);
- range: centre (free) and half-width (softplus, >= 0); score: IoU-estimate logit;
- cardinal: 3-way logits (dominant axis component); label: fine semantic label logits.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from funart.model.config import ModelConfig
from funart.model.layers import MLP
from funart.model.outputs import StageOutput


class PredictionHeads(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.d_model
        self.class_head = nn.Linear(d, cfg.num_classes)
        self.mask_embed = MLP(d, d, d, 3)
        self.axis_head = MLP(d, d, 3, 2)
        self.origin_head = MLP(d, d, 3, 2)
        self.range_head = MLP(d, d, 2, 2)
        self.score_head = MLP(d, d, 1, 2)
        self.cardinal_head = nn.Linear(d, 3)
        self.label_head = nn.Linear(d, cfg.num_fine_labels)
        self.origin_from_centroid = cfg.origin_mode == "centroid_offset"  # "absolute": the head alone

    def forward(self, q: torch.Tensor, mask_features: torch.Tensor, token_pos: torch.Tensor) -> StageOutput:
        mask_logits = torch.einsum("bkd,bnd->bkn", self.mask_embed(q), mask_features)  # [B, K, d] x [B, N, d] -> [B, K, N]
        with torch.autocast(device_type=q.device.type, enabled=False):  # positions stay fp32 under bf16 autocast
            weights = torch.sigmoid(mask_logits.detach().float())  # [B, K, N]
            centroid = (weights @ token_pos.float()) / weights.sum(-1, keepdim=True).clamp_min(1e-6)  # [B, K, N] x [B, N, 3] -> [B, K, 3]
        axis = F.normalize(self.axis_head(q).float(), dim=-1, eps=1e-6)
        rng = self.range_head(q).float()
        return StageOutput(
            class_logits=self.class_head(q),
            mask_logits=mask_logits,
            axis=axis,
            origin=self.origin_head(q).float() + (centroid if self.origin_from_centroid else 0.0),
            range_centre=rng[..., 0],
            range_half_width=F.softplus(rng[..., 1]),
            score_logits=self.score_head(q)[..., 0],
            cardinal_logits=self.cardinal_head(q),
            label_logits=self.label_head(q),
        )
