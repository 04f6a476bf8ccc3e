"""The shipped native SC-VAE (assets/native_scvae): loads, aligns, beats trivial baselines.

Skips when the weights are not installed (they are trained by `funart backbone train`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from funart.backbone import features as features_mod
from funart.backbone.features import FeatureExtractor, load_backbone
from funart.backbone.vae_eval import evaluate_reconstruction

pytestmark = pytest.mark.skipif(
    not (features_mod.NATIVE_DIR / "encoder.safetensors").is_file(), reason="native SC-VAE weights not installed"
)


@pytest.fixture(scope="module")
def native():
    return load_backbone("native", device="cpu")


def test_native_config_and_card(native):
    assert native.kind == "native" and native.downsample == 16 and native.latent_channels == 32
    card = (features_mod.NATIVE_DIR / "MODEL_CARD.md").read_text()
    assert "Reconstruction" in card and "baseline" in card
    metrics = json.loads((features_mod.NATIVE_DIR / "metrics.json").read_text())
    assert metrics["backbone"]["id"] == native.backbone_id


def test_native_features_on_a_heldout_object(native, heldout_object):
    f = FeatureExtractor(native, threads=1)(heldout_object)
    assert f.f0.shape == (len(heldout_object.coords), native.f0_channels)
    assert np.array_equal(f.f0_coords, heldout_object.coords)
    assert np.all(np.isfinite(f.f0)) and np.all(np.isfinite(f.z))
    assert f.z.shape[1] == 32 and f.z_coords.max() < 4


def test_native_reconstruction_beats_baselines(native, heldout_object):
    m = evaluate_reconstruction(native, [heldout_object], predicted_structure=False)
    assert m["flags"]["f1"] > m["flags_baseline_all_true"]["f1"] + 0.2
    assert m["flags"]["accuracy"] > m["flags_baseline_all_false"]["accuracy"] + 0.1
    assert m["subdivision"]["accuracy"] > 0.6
