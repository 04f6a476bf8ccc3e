"""FunArtPredictor: selected backbone tokens of one object -> per-query parts and joints.

Roles (Mask2Former): token projection with positional encodings -> Transformer encoder over the
surface tokens (the "pixel decoder", giving per-token mask features) -> masked-attention part
decoder with K queries -> per-query heads at every stage.
"""

from __future__ import annotations

import logging

import torch
from torch import nn

from funart.errors import ModelError
from funart.model.config import ModelConfig
from funart.model.decoder import PartDecoder
from funart.model.layers import EncoderLayer, LocalContext, PositionEmbedding, knn_indices
from funart.model.outputs import PredictorOutput
from funart.model.tokens import TokenBatch

log = logging.getLogger(__name__)


class FunArtPredictor(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.surface_proj = nn.Sequential(nn.Linear(cfg.f0_dim, d), nn.LayerNorm(d))
        self.latent_proj = nn.Sequential(nn.Linear(cfg.z_dim, d), nn.LayerNorm(d))
        self.pos_embed = PositionEmbedding(cfg.num_pos_freqs, d)  # shared: one canonical frame
        self.token_type = nn.Embedding(2, d)  # 0 = surface (F0), 1 = latent (Z)
        self.local_context = nn.ModuleList(LocalContext(d) for _ in range(cfg.local_context_layers))
        self.encoder = nn.ModuleList(EncoderLayer(d, cfg.num_heads, cfg.ffn_dim, cfg.dropout) for _ in range(cfg.num_encoder_layers))
        self.encoder_norm = nn.LayerNorm(d)
        self.mask_features = nn.Linear(d, d)
        self.decoder = PartDecoder(cfg)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def check_batch(self, batch: TokenBatch) -> None:
        cfg = self.cfg
        if batch.f0.ndim != 3 or batch.f0.shape[-1] != cfg.f0_dim:
            raise ModelError(f"model preset {cfg.name!r} expects F0 features (B, N, {cfg.f0_dim}), got {tuple(batch.f0.shape)}")
        if batch.z.ndim != 3 or batch.z.shape[-1] != cfg.z_dim:
            raise ModelError(f"model preset {cfg.name!r} expects Z latents (B, L, {cfg.z_dim}), got {tuple(batch.z.shape)}")
        if batch.f0_pos.shape != (*batch.f0.shape[:2], 3) or batch.z_pos.shape != (*batch.z.shape[:2], 3):
            raise ModelError(f"token positions do not match tokens: f0_pos {tuple(batch.f0_pos.shape)}, z_pos {tuple(batch.z_pos.shape)}")

    def forward(self, batch: TokenBatch, need_weights: bool = False) -> PredictorOutput:
        """Predict parts for a batch of selected tokens (canonical frame)."""
        self.check_batch(batch)
        surface_pos = self.pos_embed(batch.f0_pos) + self.token_type.weight[0]  # [B, N, d]
        latent_pos = self.pos_embed(batch.z_pos) + self.token_type.weight[1]  # [B, L, d]
        x = self.surface_proj(batch.f0)
        if self.cfg.position_in_tokens:
            x = x + surface_pos
        if len(self.local_context):
            neighbours = knn_indices(batch.f0_pos, self.cfg.local_context_k)
            for layer in self.local_context:
                x = layer(x, batch.f0_pos.float(), neighbours)
        for layer in self.encoder:
            x = layer(x, surface_pos)
        x = self.encoder_norm(x)
        latent = self.latent_proj(batch.z)
        if self.cfg.position_in_tokens:
            latent = latent + latent_pos
        if not self.cfg.use_latent_tokens:  # F0-only ablation: no Z tokens in the decoder's memory
            latent, latent_pos = latent[:, :0], latent_pos[:, :0]
        stages, weights, blocks = self.decoder(
            x, surface_pos, latent, latent_pos, self.mask_features(x), batch.f0_pos, need_weights=need_weights
        )
        return PredictorOutput(
            final=stages[-1],
            aux=tuple(stages[:-1]),
            token_pos=batch.f0_pos,
            cross_attention=tuple(weights) if need_weights else None,
            attention_blocked=tuple(blocks) if need_weights else None,
        )
