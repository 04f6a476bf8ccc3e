"""Transformer building blocks: sinusoidal position encoding, attention that can report its
weights, pre-norm encoder and decoder layers, and a small MLP.

Shapes use B = batch, N = surface tokens, L = latent tokens, K = queries, d = width, H = heads.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def sinusoidal_encoding(pos: torch.Tensor, num_freqs: int) -> torch.Tensor:
    """(..., 3) canonical positions -> (..., 6 * num_freqs) [sin, cos] of pi * 2^k * x, k < num_freqs."""
    freqs = math.pi * (2.0 ** torch.arange(num_freqs, device=pos.device, dtype=torch.float32))
    angles = pos.to(torch.float32)[..., None] * freqs  # [..., 3, F]
    enc = torch.cat([angles.sin(), angles.cos()], dim=-1)  # [..., 3, 2F]
    return enc.flatten(-2)


class PositionEmbedding(nn.Module):
    """Learned projection of the sinusoidal encoding of canonical positions to width d."""

    def __init__(self, num_freqs: int, d_model: int):
        super().__init__()
        self.num_freqs = num_freqs
        self.mlp = MLP(6 * num_freqs, d_model, d_model, 2)

    def forward(self, pos: torch.Tensor) -> torch.Tensor:
        return self.mlp(sinusoidal_encoding(pos, self.num_freqs))


class MLP(nn.Module):
    """num_layers Linear layers with ReLU in between (the Mask2Former head MLP)."""

    def __init__(self, in_dim: int, hidden_dim: int, out_dim: int, num_layers: int):
        super().__init__()
        dims = [in_dim] + [hidden_dim] * (num_layers - 1) + [out_dim]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i < len(self.layers) - 1:
                x = F.relu(x)
        return x


class Attention(nn.Module):
    """Multi-head attention with an optional boolean ``blocked`` mask (True = may not attend).

    Uses torch's fused scaled_dot_product_attention unless the weights are requested.
    Every query row must keep at least one visible key (callers guarantee it).
    """

    def __init__(self, d_model: int, num_heads: int):
        super().__init__()
        self.num_heads = num_heads
        self.head_dim = d_model // num_heads
        self.q_proj = nn.Linear(d_model, d_model)
        self.k_proj = nn.Linear(d_model, d_model)
        self.v_proj = nn.Linear(d_model, d_model)
        self.out_proj = nn.Linear(d_model, d_model)

    def _heads(self, x: torch.Tensor) -> torch.Tensor:
        B, T, _ = x.shape
        return x.view(B, T, self.num_heads, self.head_dim).transpose(1, 2)  # [B, T, d] -> [B, H, T, d/H]

    def forward(
        self,
        query: torch.Tensor,
        key: torch.Tensor,
        value: torch.Tensor,
        blocked: torch.Tensor | None = None,
        need_weights: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """query (B, Tq, d), key/value (B, Tk, d), blocked (B, Tq, Tk) bool -> (B, Tq, d), weights (B, H, Tq, Tk)."""
        q, k, v = self._heads(self.q_proj(query)), self._heads(self.k_proj(key)), self._heads(self.v_proj(value))
        allowed = None if blocked is None else ~blocked[:, None]  # [B, 1, Tq, Tk], broadcast over heads
        if need_weights:
            logits = q @ k.transpose(-1, -2) / math.sqrt(self.head_dim)  # [B, H, Tq, Tk]
            if allowed is not None:
                logits = logits.masked_fill(~allowed, float("-inf"))
            weights = logits.softmax(-1)
            out = weights @ v
        else:
            weights = None
            out = F.scaled_dot_product_attention(q, k, v, attn_mask=allowed)
        out = out.transpose(1, 2).reshape(query.shape[0], query.shape[1], -1)  # [B, H, Tq, d/H] -> [B, Tq, d]
        return self.out_proj(out), weights


class FeedForward(nn.Module):
    def __init__(self, d_model: int, ffn_dim: int, dropout: float = 0.0):
        super().__init__()
        self.norm = nn.LayerNorm(d_model)
        self.fc1 = nn.Linear(d_model, ffn_dim)
        self.fc2 = nn.Linear(ffn_dim, d_model)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.dropout(self.fc2(self.dropout(F.gelu(self.fc1(self.norm(x))))))


class EncoderLayer(nn.Module):
    """Pre-norm self-attention over surface tokens; the position embedding is added to q and k."""

    def __init__(self, d_model: int, num_heads: int, ffn_dim: int, dropout: float = 0.0):
        super().__init__()
        self.norm = nn.LayerNorm(d_model)
        self.attn = Attention(d_model, num_heads)
        self.ffn = FeedForward(d_model, ffn_dim, dropout)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
        h = self.norm(x)
        out, _ = self.attn(h + pos, h + pos, h)
        return self.ffn(x + self.dropout(out))


class DecoderLayer(nn.Module):
    """Mask2Former's decoder layer, pre-norm: masked cross-attention to the tokens, then
    self-attention among queries, then a feed-forward block."""

    def __init__(self, d_model: int, num_heads: int, ffn_dim: int, dropout: float = 0.0):
        super().__init__()
        self.cross_norm = nn.LayerNorm(d_model)
        self.cross_attn = Attention(d_model, num_heads)
        self.self_norm = nn.LayerNorm(d_model)
        self.self_attn = Attention(d_model, num_heads)
        self.ffn = FeedForward(d_model, ffn_dim, dropout)
        self.dropout = nn.Dropout(dropout)

    def forward(
        self,
        queries: torch.Tensor,
        query_pos: torch.Tensor,
        memory: torch.Tensor,
        memory_pos: torch.Tensor,
        blocked: torch.Tensor,
        need_weights: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """queries (B, K, d), memory (B, N+L, d) = [surface tokens; latent tokens], blocked (B, K, N+L)."""
        h = self.cross_norm(queries)
        out, weights = self.cross_attn(h + query_pos, memory + memory_pos, memory, blocked, need_weights)
        queries = queries + self.dropout(out)
        h = self.self_norm(queries)
        out, _ = self.self_attn(h + query_pos, h + query_pos, h)
        queries = queries + self.dropout(out)
        return self.ffn(queries), weights


def knn_indices(pos: torch.Tensor, k: int) -> torch.Tensor:
    """(B, N, 3) positions -> (B, N, k) indices of each token's k nearest tokens, itself first.

    Exact copies of a token (farthest-point sampling repeats rows of objects smaller than N) come
    after every distinct neighbour, so they do not fill the neighbourhood with zero offsets."""
    k = min(k, pos.shape[1])
    dist = torch.cdist(pos.float(), pos.float())  # [B, N, N]
    eye = torch.eye(pos.shape[1], dtype=torch.bool, device=pos.device)
    far = dist.amax() + 1.0
    dist = dist.masked_fill((dist <= 1e-9) & ~eye, far).masked_fill(eye, -1.0)  # self first, copies last
    return dist.topk(k, dim=-1, largest=False).indices


class LocalContext(nn.Module):
    """EdgeConv (DGCNN) over each token's k nearest tokens, residual and pre-norm:
    x_i + max_j MLP([h_i, h_j - h_i, (p_j - p_i) / r]), h = LayerNorm(x), r = the mean distance
    to the k-th neighbour.

    Global attention compares tokens anywhere on the object; what tells a door from its frame is
    local (a gap line, a depth step, a handle next to an edge), so this layer hands every token its
    neighbourhood's geometry before the encoder."""

    def __init__(self, d_model: int):
        super().__init__()
        self.norm = nn.LayerNorm(d_model)
        self.mlp = MLP(2 * d_model + 3, d_model, d_model, 2)

    def forward(self, x: torch.Tensor, pos: torch.Tensor, neighbours: torch.Tensor) -> torch.Tensor:
        """x (B, N, d), pos (B, N, 3), neighbours (B, N, k) -> (B, N, d)."""
        B, N, k = neighbours.shape
        h = self.norm(x)
        flat = neighbours.reshape(B, N * k, 1)
        h_j = torch.gather(h, 1, flat.expand(-1, -1, h.shape[-1])).view(B, N, k, -1)  # [B, N, k, d]
        p_j = torch.gather(pos, 1, flat.expand(-1, -1, 3)).view(B, N, k, 3)
        rel = p_j - pos[:, :, None]
        radius = rel[:, :, -1].norm(dim=-1).mean(-1).clamp_min(1e-6)[:, None, None, None]  # [B, 1, 1, 1]
        edge = torch.cat([h[:, :, None].expand(-1, -1, k, -1), h_j - h[:, :, None], rel / radius], dim=-1)
        return x + self.mlp(edge).max(dim=2).values
