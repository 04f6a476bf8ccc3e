"""Masked cross-attention: surface tokens gated by the previous stage's masks, Z always visible."""

from __future__ import annotations

import torch

from funart.model.decoder import attention_blocked_from_masks
from funart.model.layers import Attention
from funart.model.predictor import FunArtPredictor

from .helpers import random_batch


def test_blocked_mask_rule():
    logits = torch.tensor([[[2.0, -1.0, 0.0, 3.0], [-1.0, -2.0, -3.0, -0.5]]])  # B=1, K=2, N=4
    blocked = attention_blocked_from_masks(logits, num_latent=2)
    assert blocked.shape == (1, 2, 6)
    # query 0 sees the tokens with logit > 0 (a logit of exactly 0 is blocked) and every latent token
    assert blocked[0, 0].tolist() == [False, True, True, False, False, False]
    # query 1's mask is empty: it sees every surface token (Mask2Former's rule) and the latents
    assert not blocked[0, 1].any()


def test_attention_weights_are_zero_where_blocked():
    torch.manual_seed(0)
    attn = Attention(16, 2)
    q, kv = torch.randn(1, 3, 16), torch.randn(1, 5, 16)
    blocked = torch.tensor([[[False, True, True, False, False], [True, True, True, True, False], [False] * 5]])
    out_w, w = attn(q, kv, kv, blocked, need_weights=True)
    assert (w[0, :, blocked[0]] == 0).all()
    assert (w[0, :, ~blocked[0]] > 0).all()
    torch.testing.assert_close(w.sum(-1), torch.ones(1, 2, 3))
    # the fused path (no weights) computes the same thing
    out_fused, none = attn(q, kv, kv, blocked, need_weights=False)
    assert none is None
    torch.testing.assert_close(out_fused, out_w, rtol=1e-5, atol=1e-5)
    # a blocked token's value has no influence on the output of the queries it is hidden from
    kv2 = kv.clone()
    kv2[0, 1] += 100.0
    out2, _ = attn(q, kv2, kv2, blocked, need_weights=True)
    torch.testing.assert_close(out2[0, :2], out_w[0, :2])
    assert not torch.allclose(out2[0, 2], out_w[0, 2])


def test_decoder_gates_surface_tokens_and_keeps_latents_visible(tiny_cfg):
    torch.manual_seed(0)
    model = FunArtPredictor(tiny_cfg).eval()
    batch = random_batch(tiny_cfg)
    out = model(batch, need_weights=True)
    N = tiny_cfg.num_surface_tokens
    assert len(out.cross_attention) == len(out.attention_blocked) == tiny_cfg.num_decoder_layers
    some_blocked = False
    for layer, (w, blocked) in enumerate(zip(out.cross_attention, out.attention_blocked)):
        # layer i's attention mask comes from stage i's mask logits
        expected = attention_blocked_from_masks(out.stages[layer].mask_logits, tiny_cfg.num_latent_tokens)
        assert torch.equal(blocked, expected)
        b = blocked[:, None].expand_as(w)  # [B, H, K, N + L]
        assert (w[b] == 0).all()  # a query gives zero weight to a token its mask excludes
        assert (w[..., N:] > 0).all()  # Z tokens are always visible
        some_blocked |= bool(blocked[..., :N].any())
    assert some_blocked
    # asking for the weights does not change the prediction
    plain = model(batch).final.mask_logits
    torch.testing.assert_close(plain, out.final.mask_logits, rtol=1e-4, atol=1e-4)
