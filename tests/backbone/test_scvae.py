"""SC-VAE architecture: official layout, structure reuse, batching, training signal."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from backbone_fixtures import sdf_ovoxel, sphere_sdf
from backbone_fixtures import tiny_decoder_config, tiny_encoder_config
from funart.backbone.official import official_key_report
from funart.backbone.scvae import (
    DecoderConfig,
    EncoderConfig,
    FlexiDualGridVaeEncoder,
    SparseResBlockC2S3d,
    SparseResBlockS2C3d,
    build_decoder,
    build_encoder,
    kl_divergence,
    official_decoder_config,
    official_encoder_config,
)
from funart.backbone.sparse import SparseVoxelTensor
from funart.errors import ConfigError, ModelError


def to_input(ovs):
    coords = [torch.from_numpy(o.coords) for o in ovs]
    feats = [FlexiDualGridVaeEncoder.input_features(torch.from_numpy(o.vertices), torch.from_numpy(o.flags)) for o in ovs]
    return SparseVoxelTensor.from_batch(coords, feats, ovs[0].resolution)


def test_official_architecture_keys_shapes_and_counts():
    rep = official_key_report(official_encoder_config(), official_decoder_config())
    enc, dec = rep["encoder"], rep["decoder"]
    assert enc["tensors"] == 284 and dec["tensors"] == 292
    assert 350e6 < enc["parameters"] < 358e6 and 470e6 < dec["parameters"] < 478e6
    assert enc["shapes"]["input_layer.weight"] == (64, 6)
    assert enc["shapes"]["blocks.1.4.conv1.weight"] == (32, 3, 3, 3, 128)
    assert enc["shapes"]["to_latent.weight"] == (64, 1024)
    assert dec["shapes"]["blocks.0.4.conv1.weight"] == (4096, 3, 3, 3, 1024)
    assert dec["shapes"]["blocks.0.4.to_subdiv.weight"] == (8, 1024)
    assert dec["shapes"]["output_layer.weight"] == (7, 64)
    convnext = sorted(k for k in enc["shapes"] if k.startswith("blocks.1.0."))
    assert convnext == sorted(
        f"blocks.1.0.{n}.{p}" for n in ("norm", "conv", "mlp.0", "mlp.2") for p in ("weight", "bias")
    )
    assert "blocks.1.4.norm2.weight" not in enc["shapes"]  # norm2 has no affine


def test_encoder_decoder_shapes_and_structure_reuse(sphere16, tiny_configs):
    enc_cfg, dec_cfg = tiny_configs
    enc, dec = build_encoder(enc_cfg), build_decoder(dec_cfg)
    x = to_input([sphere16])
    with torch.no_grad():
        e = enc(x)
        d = dec(e.z)
    assert e.z.stride == 4 and e.z.channels == 4 and e.mean.shape == e.logvar.shape == (e.z.num_voxels, 4)
    assert torch.equal(e.z.feats, e.mean)
    coarse = {tuple(c) for c in (torch.from_numpy(sphere16.coords) // 4).tolist()}
    assert {tuple(c) for c in e.z.coords[:, 1:].tolist()} == coarse
    # Decoding the encoder's own output follows its structure: rows = input voxels, in order.
    assert d.structure_reused
    assert torch.equal(d.voxels.coords, x.coords)
    assert d.f0.shape == (x.num_voxels, 8) and d.vertices.shape == (x.num_voxels, 3)
    assert d.flag_logits.shape == (x.num_voxels, 3) and d.split_weight.shape == (x.num_voxels, 1)
    assert float(d.vertices.min()) >= -0.5 and float(d.vertices.max()) <= 1.5  # 2 sigmoid - 0.5
    assert float(d.split_weight.min()) >= 0
    # F0 is layer-normed without affine.
    torch.testing.assert_close(d.f0.mean(1), torch.zeros(x.num_voxels), atol=1e-4, rtol=0)
    # Subdivision targets come from the encoder's packing.
    assert [t.shape for t in d.subdiv_target] == [(e.z.num_voxels, 8), (len(set(map(tuple, (torch.from_numpy(sphere16.coords) // 2).tolist()))), 8)]
    assert [lg.shape for lg in d.subdiv_logits] == [t.shape for t in d.subdiv_target]


def test_decoder_without_cache_predicts_structure(sphere16, tiny_configs):
    enc, dec = build_encoder(tiny_configs[0]), build_decoder(tiny_configs[1])
    x = to_input([sphere16])
    with torch.no_grad():
        z = enc(x).z
        for blk in dec.modules():
            if isinstance(blk, SparseResBlockC2S3d):
                blk.to_subdiv.weight.zero_()
                blk.to_subdiv.bias.fill_(5.0)  # every child created
        d = dec(z, reuse_structure=False)
        assert not d.structure_reused
        assert d.voxels.num_voxels == z.num_voxels * 64
        fresh = SparseVoxelTensor(z.coords, z.feats, z.spatial_shape, z.batch_size, z.stride)  # no cache
        d2 = dec(fresh)
        assert not d2.structure_reused and torch.equal(d2.voxels.coords, d.voxels.coords)
        assert all(t is None for t in d2.subdiv_target)
        with pytest.raises(ModelError, match="max_voxels"):
            dec(fresh, max_voxels=100)


def test_batch_equals_single(shapes16, tiny_configs):
    enc, dec = build_encoder(tiny_configs[0]), build_decoder(tiny_configs[1])
    with torch.no_grad():
        xb = to_input(shapes16)
        eb = enc(xb)
        db = dec(eb.z)
        start = 0
        for b, ov in enumerate(shapes16):
            e1 = enc(to_input([ov]))
            d1 = dec(e1.z)
            rows = eb.z.coords[:, 0] == b
            torch.testing.assert_close(eb.mean[rows], e1.mean, atol=1e-5, rtol=1e-4)
            n = len(ov.coords)
            torch.testing.assert_close(db.f0[start : start + n], d1.f0, atol=1e-4, rtol=1e-4)
            start += n


def test_s2c_block_matches_manual_formula():
    torch.manual_seed(3)
    blk = SparseResBlockS2C3d(4, 16)
    with torch.no_grad():
        blk.conv2.weight.normal_()  # zero-initialised by default: make it matter
    coords = torch.tensor([[0, 0, 0, 0], [0, 1, 0, 0], [0, 1, 1, 1], [0, 2, 2, 3]])
    x = SparseVoxelTensor(coords, torch.randn(4, 4), (4, 4, 4), 1)
    with torch.no_grad():
        out = blk(x)
        # Manual: skip = pack(x) -> (Nc, 32) reshaped (Nc, 16, 2) averaged.
        packed = torch.zeros(2, 8, 4)
        packed[0, 0], packed[0, 1], packed[0, 7], packed[1, 4] = x.feats[0], x.feats[1], x.feats[2], x.feats[3]
        skip = packed.reshape(2, 32).reshape(2, 16, 2).mean(-1)
        h = blk.conv1(x.replace(F.silu(blk.norm1(x.feats))))
        hp = torch.zeros(2, 8, 2)
        hp[0, 0], hp[0, 1], hp[0, 7], hp[1, 4] = h.feats[0], h.feats[1], h.feats[2], h.feats[3]
        hc = SparseVoxelTensor(torch.tensor([[0, 0, 0, 0], [0, 1, 1, 1]]), F.silu(F.layer_norm(hp.reshape(2, 16), (16,), eps=1e-6)), (2, 2, 2), 1)
        expect = blk.conv2(hc).feats + skip
    assert out.coords.tolist() == [[0, 0, 0, 0], [0, 1, 1, 1]]
    torch.testing.assert_close(out.feats, expect, atol=1e-5, rtol=1e-5)


def test_c2s_skip_is_repeat_interleave():
    blk = SparseResBlockC2S3d(16, 8)  # C/8 = 2 channels per child, repeated 4x
    coarse = SparseVoxelTensor(torch.tensor([[0, 0, 0, 0]]), torch.randn(1, 16), (1, 1, 1), 1, stride=2)
    with torch.no_grad():
        blk.to_subdiv.weight.zero_()
        blk.to_subdiv.bias.copy_(torch.tensor([1.0, -1, -1, 1, -1, -1, -1, -1]))  # children 0 and 3
        fine, logits = blk(coarse)  # conv2 is zero-initialised: out = skip
    assert fine.coords.tolist() == [[0, 0, 0, 0], [0, 1, 1, 0]] and fine.stride == 1
    x = coarse.feats.reshape(8, 2)
    torch.testing.assert_close(fine.feats, torch.stack([x[0], x[3]]).repeat_interleave(4, dim=1))
    assert logits.shape == (1, 8)


def test_training_reduces_reconstruction_loss(sphere16, tiny_configs):
    enc, dec = build_encoder(tiny_configs[0]), build_decoder(tiny_configs[1])
    params = list(enc.parameters()) + list(dec.parameters())
    opt = torch.optim.Adam(params, lr=5e-3)
    v, fl = torch.from_numpy(sphere16.vertices), torch.from_numpy(sphere16.flags).float()
    losses = []
    for _ in range(12):
        x = to_input([sphere16])
        e = enc(x)
        d = dec(e.z)
        loss = F.mse_loss(d.vertices, v) + F.binary_cross_entropy_with_logits(d.flag_logits, fl)
        loss = loss + sum(F.binary_cross_entropy_with_logits(lg, t.float()) for lg, t in zip(d.subdiv_logits, d.subdiv_target))
        loss = loss + 1e-6 * kl_divergence(e.mean, e.logvar)
        opt.zero_grad()
        loss.backward()
        losses.append(float(loss.detach()))
        opt.step()
    assert losses[-1] < 0.5 * losses[0]
    assert all(p.grad is not None for p in params)


def test_bf16_trunk_close_to_fp32(sphere16, tiny_configs):
    enc, dec = build_encoder(tiny_configs[0]), build_decoder(tiny_configs[1])
    x = to_input([sphere16])
    with torch.no_grad():
        ref = dec(enc(x).z).f0
        enc.set_compute_dtype(torch.bfloat16)
        dec.set_compute_dtype(torch.bfloat16)
        assert enc.blocks[1][0].conv.weight.dtype == torch.bfloat16 and enc.blocks[1][0].norm.weight.dtype == torch.float32
        out = dec(enc(to_input([sphere16])).z).f0
    assert out.dtype == torch.float32
    assert float((out - ref).abs().mean()) < 0.05


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(num_blocks=(0, 1)), "num_blocks has 2 entries"),
        (dict(block_type=("SparseResBlock3d",) * 3), "block_type 'SparseResBlock3d' is not supported"),
        (dict(model_channels=(8, 12, 32)), "divisible by 8"),
        (dict(block_args=({"use_checkpoint": False}, {"dropout": 0.1}, {})), "unknown keys"),
    ],
)
def test_encoder_config_validation(change, match):
    import dataclasses

    with pytest.raises(ConfigError, match=match):
        dataclasses.replace(tiny_encoder_config(), **change)


def test_config_args_round_trip():
    enc, dec = official_encoder_config(), official_decoder_config(512)
    assert EncoderConfig.from_args(enc.to_args()) == enc
    assert DecoderConfig.from_args(dec.to_args()) == dec
    with pytest.raises(ConfigError, match="unknown args"):
        EncoderConfig.from_args({**enc.to_args(), "foo": 1})
    with pytest.raises(ConfigError, match="missing args"):
        DecoderConfig.from_args({k: v for k, v in dec.to_args().items() if k != "resolution"})
    assert tiny_decoder_config().upsample_factor == 4


def test_odd_resolution_and_other_sizes():
    ov = sdf_ovoxel(sphere_sdf(radius=0.35), 13)  # not a multiple of the downsampling factor
    enc, dec = build_encoder(tiny_encoder_config()), build_decoder(tiny_decoder_config(resolution=13))
    with torch.no_grad():
        d = dec(enc(to_input([ov])).z)
    assert d.voxels.num_voxels == len(ov.coords)
