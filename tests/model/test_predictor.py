"""The network: shapes, gradients, parameter counts, presets and device selection."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from funart.errors import ConfigError, ModelError
from funart.model.config import CLASS_NAMES, FINE_LABELS, PRESETS, get_preset, resolve_device
from funart.model.predictor import FunArtPredictor
from funart.model.tokens import TokenBatch

from .helpers import random_batch


def test_output_shapes_every_stage(tiny_cfg):
    torch.manual_seed(0)
    model = FunArtPredictor(tiny_cfg)
    out = model(random_batch(tiny_cfg, batch_size=3))
    B, K, N = 3, tiny_cfg.num_queries, tiny_cfg.num_surface_tokens
    assert len(out.aux) == tiny_cfg.num_decoder_layers  # the initial stage + all layers but the last
    assert len(out.stages) == tiny_cfg.num_decoder_layers + 1
    for stage in out.stages:
        assert stage.class_logits.shape == (B, K, len(CLASS_NAMES))
        assert stage.mask_logits.shape == (B, K, N)
        assert stage.axis.shape == (B, K, 3)
        torch.testing.assert_close(stage.axis.norm(dim=-1), torch.ones(B, K))
        assert stage.origin.shape == (B, K, 3)
        assert stage.range_centre.shape == stage.range_half_width.shape == stage.score_logits.shape == (B, K)
        assert (stage.range_half_width >= 0).all()
        assert stage.cardinal_logits.shape == (B, K, 3)
        assert stage.label_logits.shape == (B, K, len(FINE_LABELS))


def test_gradients_reach_every_parameter(tiny_cfg):
    torch.manual_seed(0)
    model = FunArtPredictor(tiny_cfg)
    out = model(random_batch(tiny_cfg))
    loss = sum(
        s.class_logits.sum() + s.mask_logits.sum() + s.axis.sum() + s.origin.sum() + s.range_centre.sum()
        + s.range_half_width.sum() + s.score_logits.sum() + s.cardinal_logits.sum() + s.label_logits.sum()
        for s in out.stages
    )
    loss.backward()
    missing = [n for n, p in model.named_parameters() if p.grad is None or not torch.isfinite(p.grad).all()]
    assert not missing
    assert all(p.grad.abs().sum() > 0 for n, p in model.named_parameters()), [n for n, p in model.named_parameters() if p.grad.abs().sum() == 0]


def test_batch_elements_are_independent(tiny_cfg):
    torch.manual_seed(0)
    model = FunArtPredictor(tiny_cfg).eval()
    batch = random_batch(tiny_cfg, batch_size=2)
    both = model(batch).final.mask_logits
    first = model(TokenBatch(batch.f0[:1], batch.f0_pos[:1], batch.z[:1], batch.z_pos[:1])).final.mask_logits
    torch.testing.assert_close(both[:1], first, rtol=1e-4, atol=1e-4)


def test_paper_preset_parameter_count():
    n = FunArtPredictor(PRESETS["paper"]).num_parameters()
    assert 9.0e6 < n < 10.0e6, n  # the seed reports ~9.5 M


def test_presets_derive_and_validate():
    cpu = get_preset("cpu")
    assert cpu.f0_dim == 32 and cpu.z_dim == 32 and cpu.num_surface_tokens == 1024  # native SC-VAE widths; N sized for CPU training
    assert get_preset("cpu", num_queries=16).num_queries == 16
    with pytest.raises(ConfigError, match="unknown model preset 'huge'"):
        get_preset("huge")
    with pytest.raises(ConfigError, match="not divisible"):
        dataclasses.replace(cpu, num_heads=5)


def test_device_selection():
    assert resolve_device("cpu").type == "cpu"
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="CUDA is not available"):
            resolve_device("cuda")
    with pytest.raises(ConfigError):
        resolve_device("tpu")


def test_wrong_feature_width_is_a_model_error(tiny_cfg):
    model = FunArtPredictor(tiny_cfg)
    b = random_batch(tiny_cfg)
    with pytest.raises(ModelError, match="expects F0 features"):
        model(TokenBatch(b.f0[..., :3], b.f0_pos, b.z, b.z_pos))


def test_runs_under_bf16_autocast(tiny_cfg):
    """The CUDA training path uses bf16 autocast; CPU autocast exercises the same casts."""
    from funart.model.criterion import Criterion
    from funart.train.data import collate, prepare_example
    from funart.train.synthetic import synthetic_examples

    torch.manual_seed(0)
    model = FunArtPredictor(tiny_cfg)
    exs = [prepare_example(e, tiny_cfg) for e in synthetic_examples(2, 0, f0_dim=tiny_cfg.f0_dim, z_dim=tiny_cfg.z_dim, n_points=160, n_latent=24)]
    tokens, targets = collate(exs)
    with torch.autocast(device_type="cpu", dtype=torch.bfloat16):
        out = model(tokens)
    assert out.final.mask_logits.dtype == torch.bfloat16 and out.final.origin.dtype == torch.float32
    fp32 = model(tokens).final.origin
    torch.testing.assert_close(out.final.origin, fp32, atol=0.05, rtol=0.05)
    loss = Criterion()(out, targets).total
    assert loss.dtype == torch.float32 and torch.isfinite(loss)
    loss.backward()
    assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None)


@pytest.mark.parametrize("in_tokens", [False, True])
def test_positions_in_tokens_let_masks_separate_identical_geometry(tiny_cfg, in_tokens):
    # Every surface token has the same F0 feature (a flat panel looks the same everywhere). With
    # positions only in the attention keys (weights v1 / v2) every value is identical, so each
    # query's mask logits are constant over the tokens: two identical doors cannot be told apart.
    cfg = dataclasses.replace(tiny_cfg, position_in_tokens=in_tokens)
    torch.manual_seed(0)
    model = FunArtPredictor(cfg).eval()
    batch = random_batch(cfg, batch_size=1)
    batch = TokenBatch(batch.f0[:, :1].expand_as(batch.f0).contiguous(), batch.f0_pos, batch.z, batch.z_pos)
    with torch.no_grad():
        logits = model(batch).final.mask_logits[0]  # [K, N]
    spread = (logits.max(-1).values - logits.min(-1).values).max()
    if in_tokens:
        assert spread > 1e-2
    else:
        assert spread < 1e-4


def test_local_context_sees_exactly_the_k_nearest_tokens(tiny_cfg):
    from funart.model.layers import LocalContext, knn_indices

    torch.manual_seed(0)
    pos = torch.rand(1, 30, 3)
    x = torch.randn(1, 30, tiny_cfg.d_model)
    layer = LocalContext(tiny_cfg.d_model)
    nb = knn_indices(pos, 4)
    order = torch.cdist(pos[0], pos[0]).argsort(-1)
    assert nb.shape == (1, 30, 4) and torch.equal(nb[0, :, 0], torch.arange(30))  # itself first
    assert torch.equal(nb[0].sort(-1).values, order[:, :4].sort(-1).values)
    out = layer(x, pos, nb)

    def changed(token: int) -> bool:
        x2 = x.clone()
        x2[0, token] += 10.0
        return not torch.allclose(out[0, 0], layer(x2, pos, nb)[0, 0])

    assert changed(int(order[0, 3])) and not changed(int(order[0, 4]))  # the 4th nearest counts, the 5th does not
    cfg = dataclasses.replace(tiny_cfg, local_context_layers=1, local_context_k=4)
    model = FunArtPredictor(cfg)
    model(random_batch(cfg)).final.mask_logits.sum().backward()
    assert all(p.grad is not None for p in model.local_context.parameters())


def test_knn_puts_copies_of_a_token_after_its_distinct_neighbours():
    from funart.model.layers import knn_indices

    pos = torch.tensor([[[0.0, 0, 0], [0.0, 0, 0], [0.1, 0, 0], [0.3, 0, 0]]])  # rows 0 and 1 coincide (FPS repeats)
    nb = knn_indices(pos, 3)
    assert nb[0, 0].tolist() == [0, 2, 3] and nb[0, 1].tolist() == [1, 2, 3]


def test_new_token_options_are_validated(tiny_cfg):
    for field, bad in (("local_context_layers", -1), ("local_context_layers", 2.0), ("local_context_k", 0),
                       ("position_in_tokens", "False"), ("use_latent_tokens", 1)):
        with pytest.raises(ConfigError, match=field):
            dataclasses.replace(tiny_cfg, **{field: bad})


def test_dropout_acts_in_training_only(tiny_cfg):
    torch.manual_seed(0)
    model = FunArtPredictor(dataclasses.replace(tiny_cfg, dropout=0.3))
    batch = random_batch(tiny_cfg, batch_size=2)
    a, b = model(batch).final.mask_logits, model(batch).final.mask_logits
    assert not torch.equal(a, b)  # training mode: two passes drop different units
    model.eval()
    with torch.no_grad():
        torch.testing.assert_close(model(batch).final.mask_logits, model(batch).final.mask_logits, rtol=0, atol=0)
