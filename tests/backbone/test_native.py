"""The shipped native SC-VAEs: v1 (assets/native_scvae, the default) and v2 (assets/native_scvae_v2,
by name, not the default) load through the strict loader, have their architecture's shape, their
cards and metrics name these weights, and they beat trivial baselines on a held-out object.

Each skips when its weights are not installed (trained by `funart backbone train`, exported by
`funart backbone export`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from funart.backbone import features as features_mod
from funart.backbone.features import FeatureExtractor, load_backbone
from funart.backbone.native import get_architecture
from funart.backbone.vae_eval import evaluate_reconstruction

SHIPPED = {
    # name: (architecture, folder, phrases its model card must contain, metrics record the steps)
    "native": ("v1", features_mod.NATIVE_DIR, ("reconstruction", "baseline"), False),
    "native-v2": ("v2", features_mod.NATIVE_V2_DIR, ("not the default", "probe"), True),
}


@pytest.fixture(scope="module", params=list(SHIPPED))
def shipped(request):
    """(name, architecture, folder, loaded backbone) of one shipped SC-VAE."""
    arch_name, folder, _, _ = SHIPPED[request.param]
    if not (folder / "encoder.safetensors").is_file():
        pytest.skip(f"{request.param} SC-VAE weights not installed ({folder})")
    return request.param, get_architecture(arch_name), folder, load_backbone(request.param, device="cpu")


def test_shape_card_and_metrics(shipped):
    name, arch, folder, backbone = shipped
    _, _, phrases, records_steps = SHIPPED[name]
    assert backbone.kind == "native" and backbone.downsample == arch.downsample
    assert backbone.f0_channels == arch.f0_channels and backbone.latent_channels == arch.latent_channels == 32
    assert backbone.encoder.config.model_channels == arch.encoder_channels
    card = (folder / "MODEL_CARD.md").read_text().lower()
    assert all(p in card for p in phrases), (name, phrases)
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["backbone"]["id"] == backbone.backbone_id
    if records_steps:
        training = json.loads((folder / "training.json").read_text())
        assert training["steps"] == metrics["backbone"]["steps"]


def test_the_default_is_v1():
    if not (features_mod.NATIVE_DIR / "encoder.safetensors").is_file():
        pytest.skip("native SC-VAE weights not installed")
    assert load_backbone(device="cpu").downsample == get_architecture("v1").downsample == 16


def test_features_and_reconstruction_on_a_held_out_object(shipped, heldout_object):
    _, arch, _, backbone = shipped
    ov = heldout_object
    f = FeatureExtractor(backbone, threads=1)(ov)
    assert f.f0.shape == (len(ov.coords), arch.f0_channels) and np.array_equal(f.f0_coords, ov.coords)
    assert np.all(np.isfinite(f.f0)) and np.all(np.isfinite(f.z))
    assert f.z.shape[1] == 32 and f.z_coords.max() < ov.resolution // arch.downsample
    m = evaluate_reconstruction(backbone, [ov], predicted_structure=False)
    assert m["flags"]["f1"] > m["flags_baseline_all_true"]["f1"] + 0.2
    assert m["flags"]["accuracy"] > m["flags_baseline_all_false"]["accuracy"] + 0.1
    assert m["subdivision"]["accuracy"] > 0.6
