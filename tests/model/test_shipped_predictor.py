"""The shipped predictor weights (assets/predictor/cpu.safetensors) and their fp16 export."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from funart.model.checkpoint import load_weights, read_safetensors, save_weights
from funart.model.predictor import FunArtPredictor
from funart.train.ship import export_weights

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "assets" / "predictor" / "cpu.safetensors"
NATIVE = REPO / "assets" / "native_scvae"


def test_fp16_export_loads_into_the_fp32_model(tmp_path, tiny_cfg):
    torch.manual_seed(0)
    model = FunArtPredictor(tiny_cfg)
    src = save_weights(model, tmp_path / "m.safetensors")
    dst = export_weights(src, tmp_path / "m16.safetensors", {"backbone_id": "abc"})
    tensors, meta = read_safetensors(dst)
    assert meta["backbone_id"] == "abc" and meta["dtype"] == "float16"
    assert all(v.dtype == torch.float16 for v in tensors.values() if v.is_floating_point())
    loaded = load_weights(dst, "tiny")
    for name, p in loaded.state_dict().items():
        ref = model.state_dict()[name]
        assert p.dtype == ref.dtype == torch.float32
        assert torch.allclose(p, ref, rtol=1e-3, atol=1e-4), name


@pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped predictor weights")
def test_shipped_weights_fit_the_cpu_preset_and_the_shipped_backbone():
    model = load_weights(SHIPPED, "cpu")  # raises when the config differs from the preset
    _, meta = read_safetensors(SHIPPED)
    assert SHIPPED.stat().st_size < 8e6
    if not NATIVE.is_dir():
        pytest.skip("no shipped native SC-VAE")
    from funart.backbone.features import backbone_id_of
    from funart.backbone.official import find_checkpoints

    enc, dec = find_checkpoints(NATIVE)
    assert meta["backbone_id"] == backbone_id_of(enc, dec), "predictor trained on features of another SC-VAE"
    decoder = json.loads((NATIVE / "decoder.json").read_text())["args"]
    assert model.cfg.f0_dim == decoder["model_channels"][-1] and model.cfg.z_dim == decoder["latent_channels"]


@pytest.mark.slow
@pytest.mark.skipif(not (SHIPPED.is_file() and NATIVE.is_dir()), reason="no shipped predictor / backbone")
def test_shipped_predictor_finds_parts_of_a_held_out_procedural_object():
    from funart.backbone import FeatureExtractor, load_backbone
    from funart.model.inference import InferenceConfig, PartPredictor
    from funart.pipeline.methods import DecoderMethod
    from funart.pipeline.predict import predict_object
    from funart.procgen import generate_object

    obj = generate_object("base_cabinet", 100000)  # funart-synth-val seed, not trained on
    method = DecoderMethod(PartPredictor.from_weights(SHIPPED, "cpu", "cpu", config=InferenceConfig(min_score=0.05)), FeatureExtractor(load_backbone("native", "cpu"), threads=1))
    pred = predict_object(method, obj, 64)
    assert pred.ovoxel is not None
    movable = [p for p in pred.obj.parts if p.kind != "fixed"]
    assert movable, "no movable part predicted on a cabinet (even at min_score 0.05, the evaluation threshold)"
    for p in movable:
        m = np.asarray(p.grounding.mask)
        assert p.grounding.mask_domain == "ovoxel" and m.size and m.max() < len(pred.ovoxel)
