"""The shipped native SC-VAE v2 (assets/native_scvae_v2, by name, not the default): loads through
the strict loader, has the v2 shape (8x, F0 64 channels), its card and metrics name these weights.

Skips when the weights are not installed (they are exported by `funart backbone export`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from funart.backbone import features as features_mod
from funart.backbone.features import FeatureExtractor, load_backbone
from funart.backbone.native import get_architecture
from funart.backbone.vae_eval import evaluate_reconstruction

pytestmark = pytest.mark.skipif(
    not (features_mod.NATIVE_V2_DIR / "encoder.safetensors").is_file(), reason="native SC-VAE v2 weights not installed"
)


@pytest.fixture(scope="module")
def native_v2():
    return load_backbone("native-v2", device="cpu")


def test_v2_shape_card_and_metrics(native_v2):
    arch = get_architecture("v2")
    assert native_v2.kind == "native" and native_v2.downsample == arch.downsample == 8
    assert native_v2.f0_channels == 64 and native_v2.encoder.config.model_channels == arch.encoder_channels
    card = (features_mod.NATIVE_V2_DIR / "MODEL_CARD.md").read_text()
    assert "not the default" in card and "probe" in card.lower()
    metrics = json.loads((features_mod.NATIVE_V2_DIR / "metrics.json").read_text())
    assert metrics["backbone"]["id"] == native_v2.backbone_id
    training = json.loads((features_mod.NATIVE_V2_DIR / "training.json").read_text())
    assert training["steps"] == metrics["backbone"]["steps"]
    # the default stays v1
    assert load_backbone(device="cpu").downsample == 16


def test_v2_features_and_reconstruction_on_a_held_out_object(native_v2, heldout_object):
    ov = heldout_object
    f = FeatureExtractor(native_v2, threads=1)(ov)
    assert f.f0.shape == (len(ov.coords), 64) and np.array_equal(f.f0_coords, ov.coords)
    assert np.all(np.isfinite(f.f0)) and f.z.shape[1] == 32 and f.z_coords.max() < 8
    m = evaluate_reconstruction(native_v2, [ov], predicted_structure=False)
    assert m["flags"]["f1"] > m["flags_baseline_all_true"]["f1"] + 0.2
    assert m["subdivision"]["accuracy"] > 0.6
