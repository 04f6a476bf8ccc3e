"""FeatureExtractor: Z / F0 layout, batching, cache, backbone loading, input validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from backbone_fixtures import SimpleOVoxel
from backbone_fixtures import tiny_decoder_config, tiny_encoder_config
from funart.backbone import features as features_mod
from funart.backbone.features import (
    BackboneFeatures,
    FeatureExtractor,
    backbone_from_modules,
    load_backbone,
    ovoxel_hash,
)
from funart.backbone.scvae import build_decoder, build_encoder
from funart.errors import ConfigError, InputError, ModelError
from test_official import write_official


@pytest.fixture
def backbone():
    return backbone_from_modules(build_encoder(tiny_encoder_config()), build_decoder(tiny_decoder_config()))


def test_features_layout(backbone, sphere16):
    f = FeatureExtractor(backbone)(sphere16)
    n = len(sphere16.coords)
    assert f.f0.shape == (n, 8) and f.f0.dtype == np.float32
    assert np.array_equal(f.f0_coords, sphere16.coords)  # row i = input voxel i
    np.testing.assert_allclose(f.f0_positions, (sphere16.coords + sphere16.vertices) / 16 - 0.5, atol=1e-6)
    cells = np.unique(sphere16.coords // 4, axis=0)
    assert f.z.shape == (len(cells), 4) and f.downsample == 4 and f.resolution == 16
    assert np.array_equal(f.z_coords, cells)  # sorted (x, y, z)
    np.testing.assert_allclose(f.z_positions, (cells + 0.5) * 4 / 16 - 0.5)
    assert np.all(np.abs(f.z_positions) < 0.5) and f.backbone_id == backbone.backbone_id


def test_batch_equals_single_and_order(backbone, shapes16):
    fx = FeatureExtractor(backbone, max_batch_objects=2)
    batch = fx.extract_batch(shapes16)
    for ov, fb in zip(shapes16, batch):
        f1 = fx(ov)
        np.testing.assert_allclose(fb.f0, f1.f0, atol=1e-4, rtol=1e-4)
        np.testing.assert_allclose(fb.z, f1.z, atol=1e-5, rtol=1e-4)
        assert np.array_equal(fb.f0_coords, ov.coords)


def test_mixed_resolutions_keep_order(backbone, sphere16):
    from backbone_fixtures import sdf_ovoxel, sphere_sdf

    ov8 = sdf_ovoxel(sphere_sdf(radius=0.3), 8)
    out = FeatureExtractor(backbone).extract_batch([ov8, sphere16, ov8])
    assert [f.resolution for f in out] == [8, 16, 8]
    np.testing.assert_allclose(out[0].f0, out[2].f0, atol=1e-5)


def test_cache_round_trip(tmp_path, backbone, sphere16, monkeypatch):
    fx = FeatureExtractor(backbone, cache_dir=tmp_path)
    f1 = fx(sphere16)
    files = list(tmp_path.rglob("*.npz"))
    assert len(files) == 1 and files[0].stem == ovoxel_hash(sphere16)
    assert files[0].parent.name == f"{backbone.backbone_id[:16]}-float32"

    def boom(*a, **k):
        raise AssertionError("the cached object must not be recomputed")

    monkeypatch.setattr(FeatureExtractor, "_run", boom)
    f2 = fx(sphere16)
    for field in ("z", "z_coords", "z_positions", "f0", "f0_coords", "f0_positions"):
        assert np.array_equal(getattr(f1, field), getattr(f2, field))
    # A changed input misses the cache.
    moved = dataclasses.replace(sphere16, vertices=np.clip(sphere16.vertices + 0.01, 0, 1))
    with pytest.raises(AssertionError, match="recomputed"):
        fx(moved)


def test_features_save_load(tmp_path, backbone, sphere16):
    f = FeatureExtractor(backbone)(sphere16)
    f.save(tmp_path / "f.npz")
    g = BackboneFeatures.load(tmp_path / "f.npz")
    assert np.array_equal(f.f0, g.f0) and g.backbone_id == f.backbone_id and g.resolution == 16
    (tmp_path / "bad.npz").write_bytes(b"nope")
    with pytest.raises(InputError, match="bad.npz"):
        BackboneFeatures.load(tmp_path / "bad.npz")


def test_input_validation(backbone):
    fx = FeatureExtractor(backbone)
    ok = SimpleOVoxel(np.zeros((1, 3), np.int32), np.full((1, 3), 0.5, np.float32), np.zeros((1, 3), bool), 8)
    with pytest.raises(InputError, match="no field 'flags'"):
        fx(type("X", (), {"coords": ok.coords, "vertices": ok.vertices, "resolution": 8})())
    with pytest.raises(InputError, match=r"coords must lie in \[0, 8\)"):
        fx(dataclasses.replace(ok, coords=np.full((1, 3), 8, np.int32)))
    with pytest.raises(InputError, match="shape"):
        fx(dataclasses.replace(ok, flags=np.zeros((2, 3), bool)))


def test_load_backbone_from_official_folder(tmp_path, sphere16):
    enc, dec = build_encoder(tiny_encoder_config()), build_decoder(tiny_decoder_config())
    write_official(tmp_path / "ckpts", enc, dec)
    bb = load_backbone(tmp_path, device="cpu")
    assert bb.kind == "official" and bb.device.type == "cpu" and bb.downsample == 4
    bb2 = load_backbone(tmp_path, device="auto", dtype="bf16")
    assert bb2.backbone_id == bb.backbone_id and bb2.dtype == torch.bfloat16
    f32, f16 = FeatureExtractor(bb)(sphere16), FeatureExtractor(bb2)(sphere16)
    assert f16.f0.dtype == np.float32 and float(np.abs(f32.f0 - f16.f0).mean()) < 0.05
    desc = bb.describe()
    assert desc["encoder"]["model_channels"] == [8, 16, 32] and desc["f0_channels"] == 8
    with pytest.raises(ConfigError, match="float16 is a GPU dtype"):
        load_backbone(tmp_path, device="cpu", dtype="float16")
    with pytest.raises(ConfigError, match="unknown"):
        load_backbone(tmp_path, device="cpu", dtype="int8")


def test_mismatched_pair_rejected(tmp_path):
    enc = build_encoder(tiny_encoder_config())
    dec = build_decoder(tiny_decoder_config(latent=6))
    write_official(tmp_path, enc, dec)
    with pytest.raises(ModelError, match="latent_channels 4 != decoder 6"):
        load_backbone(tmp_path, device="cpu")


def test_native_missing_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(features_mod, "NATIVE_DIR", tmp_path / "absent")
    with pytest.raises(ModelError, match="native SC-VAE is not installed"):
        load_backbone("native", device="cpu")
    monkeypatch.setattr(features_mod, "NATIVE_V2_DIR", tmp_path / "absent2")
    with pytest.raises(ModelError, match="native-v2 SC-VAE is not installed at .*absent2"):
        load_backbone("native-v2", device="cpu")


def test_native_v2_loads_by_name(tmp_path, monkeypatch):
    enc, dec = build_encoder(tiny_encoder_config()), build_decoder(tiny_decoder_config())
    write_official(tmp_path / "v2", enc, dec)
    monkeypatch.setattr(features_mod, "NATIVE_V2_DIR", tmp_path / "v2")
    bb = load_backbone("native-v2", device="cpu")
    assert bb.kind == "native" and bb.source == str(tmp_path / "v2")


def test_threads_setting_is_restored(backbone, sphere16):
    torch.set_num_threads(2)  # the autouse fixture restores the session's setting afterwards
    before = torch.get_num_threads()
    seen = []
    orig = FeatureExtractor._run

    def spy(self, items):
        seen.append(torch.get_num_threads())
        return orig(self, items)

    FeatureExtractor._run = spy
    try:
        FeatureExtractor(backbone, threads=1)(sphere16)
    finally:
        FeatureExtractor._run = orig
    assert before == 2 and seen == [1] and torch.get_num_threads() == 2


def test_quantized_input_for_official(tmp_path, sphere16):
    from funart.ovoxel import dequantize_vertices, quantize_vertices

    enc, dec = build_encoder(tiny_encoder_config()), build_decoder(tiny_decoder_config())
    write_official(tmp_path / "ckpts", enc, dec)
    bb = load_backbone(tmp_path, device="cpu")
    auto = FeatureExtractor(bb)(sphere16)  # official: toolkit-quantised vertices by default
    exact = FeatureExtractor(bb, quantize_vertices=False)(sphere16)
    q = dataclasses.replace(sphere16, vertices=dequantize_vertices(quantize_vertices(sphere16.vertices)))
    by_hand = FeatureExtractor(bb, quantize_vertices=False)(q)
    np.testing.assert_allclose(auto.f0, by_hand.f0, atol=1e-6)
    assert not np.allclose(auto.f0, exact.f0, atol=1e-6)
    np.testing.assert_allclose(auto.f0_positions, exact.f0_positions)  # positions use exact vertices
    assert FeatureExtractor(bb).cache_key.endswith("-q8")
