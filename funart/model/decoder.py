"""The masked-attention part decoder (after Mask2Former).

K learned queries (content + positional embeddings) attend to the memory [surface tokens;
latent tokens]. Masks are predicted from the queries before the first layer and after every
layer; the next layer's cross-attention may only look at surface tokens whose mask logit is > 0
(a query whose mask is empty sees every surface token, as in Mask2Former). Latent Z tokens are
always visible. The attention mask is computed from detached logits.
"""

from __future__ import annotations

import torch
from torch import nn

from funart.model.config import ModelConfig
from funart.model.heads import PredictionHeads
from funart.model.layers import DecoderLayer
from funart.model.outputs import StageOutput


def attention_blocked_from_masks(mask_logits: torch.Tensor, num_latent: int) -> torch.Tensor:
    """(B, K, N) mask logits -> (B, K, N + L) bool, True where a query may NOT attend.

    Surface token n is visible to query k iff mask_logits[b, k, n] > 0; if no surface token is
    visible the whole surface row is unblocked; the L latent tokens are never blocked.
    """
    blocked = mask_logits.detach() <= 0  # [B, K, N]
    empty = blocked.all(-1, keepdim=True)  # [B, K, 1]
    blocked = blocked & ~empty
    latent = torch.zeros(*blocked.shape[:2], num_latent, dtype=torch.bool, device=blocked.device)
    return torch.cat([blocked, latent], dim=-1)


class PartDecoder(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.d_model
        self.query_feat = nn.Embedding(cfg.num_queries, d)
        self.query_pos = nn.Embedding(cfg.num_queries, d)
        self.layers = nn.ModuleList(DecoderLayer(d, cfg.num_heads, cfg.ffn_dim, cfg.dropout) for _ in range(cfg.num_decoder_layers))
        self.norm = nn.LayerNorm(d)
        self.heads = PredictionHeads(cfg)

    def forward_prediction_heads(
        self, queries: torch.Tensor, mask_features: torch.Tensor, token_pos: torch.Tensor, num_latent: int
    ) -> tuple[StageOutput, torch.Tensor]:
        """Heads on the normalised queries, and the attention mask for the next layer."""
        out = self.heads(self.norm(queries), mask_features, token_pos)
        return out, attention_blocked_from_masks(out.mask_logits, num_latent)

    def forward(
        self,
        surface: torch.Tensor,
        surface_pos: torch.Tensor,
        latent: torch.Tensor,
        latent_pos: torch.Tensor,
        mask_features: torch.Tensor,
        token_pos: torch.Tensor,
        need_weights: bool = False,
    ) -> tuple[list[StageOutput], list[torch.Tensor], list[torch.Tensor]]:
        """surface (B, N, d), latent (B, L, d) with their position embeddings; mask_features (B, N, d);
        token_pos (B, N, 3). Returns every stage's output, and per layer the cross-attention
        weights (when ``need_weights``) and the blocked masks used."""
        B = surface.shape[0]
        memory = torch.cat([surface, latent], dim=1)  # [B, N + L, d]
        memory_pos = torch.cat([surface_pos, latent_pos], dim=1)
        queries = self.query_feat.weight[None].expand(B, -1, -1)  # [K, d] -> [B, K, d]
        query_pos = self.query_pos.weight[None].expand(B, -1, -1)
        num_latent = latent.shape[1]
        stage, blocked = self.forward_prediction_heads(queries, mask_features, token_pos, num_latent)
        stages, weights, blocks = [stage], [], []
        for layer in self.layers:
            queries, w = layer(queries, query_pos, memory, memory_pos, blocked, need_weights)
            blocks.append(blocked)
            if w is not None:
                weights.append(w)
            stage, blocked = self.forward_prediction_heads(queries, mask_features, token_pos, num_latent)
            stages.append(stage)
        return stages, weights, blocks
