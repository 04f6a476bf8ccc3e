"""Weights on disk: round trip, wrong preset, corrupted or foreign files."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from safetensors.torch import save_file

from funart.errors import ModelError
from funart.model.checkpoint import load_weights, save_weights
from funart.model.config import get_preset
from funart.model.inference import PartPredictor
from funart.model.predictor import FunArtPredictor

from .helpers import random_batch


def test_round_trip_gives_the_same_predictions(tiny_cfg, tmp_path):
    torch.manual_seed(0)
    model = FunArtPredictor(tiny_cfg).eval()
    path = save_weights(model, tmp_path / "w.safetensors")
    back = load_weights(path, "tiny")
    batch = random_batch(tiny_cfg)
    torch.testing.assert_close(back(batch).final.mask_logits, model(batch).final.mask_logits)
    assert back.cfg == tiny_cfg and not back.training
    assert load_weights(path).cfg == tiny_cfg  # the config comes from the file


def test_wrong_preset_is_refused(tiny_cfg, tmp_path):
    path = save_weights(FunArtPredictor(tiny_cfg), tmp_path / "w.safetensors")
    with pytest.raises(ModelError, match="preset 'tiny', but preset 'cpu' was requested.*--preset tiny"):
        load_weights(path, "cpu")
    with pytest.raises(ModelError, match="num_queries"):
        load_weights(path, dataclasses.replace(tiny_cfg, num_queries=7))
    with pytest.raises(ModelError, match="preset 'tiny', but preset 'cpu'"):
        PartPredictor.from_weights(path, preset="cpu", device="cpu")


def test_weights_trained_with_dropout_load_where_the_preset_is_requested(tiny_cfg, tmp_path):
    path = save_weights(FunArtPredictor(dataclasses.replace(tiny_cfg, dropout=0.1)), tmp_path / "w.safetensors")
    model = load_weights(path, "tiny")  # dropout is a training-only field
    assert model.cfg.dropout == 0.1 and not model.training
    with pytest.raises(ModelError, match="differing fields.*num_queries") as err:
        load_weights(path, dataclasses.replace(tiny_cfg, num_queries=7))
    assert "dropout" not in str(err.value)


def test_corrupted_and_foreign_files_are_model_errors(tiny_cfg, tmp_path):
    path = save_weights(FunArtPredictor(tiny_cfg), tmp_path / "w.safetensors")
    data = path.read_bytes()
    (tmp_path / "truncated.safetensors").write_bytes(data[: len(data) // 2])
    (tmp_path / "garbage.safetensors").write_bytes(b"\x00\x01not a checkpoint at all")
    for name in ("truncated", "garbage"):
        with pytest.raises(ModelError, match=f"{name}.safetensors: not a readable safetensors checkpoint"):
            load_weights(tmp_path / f"{name}.safetensors")
    with pytest.raises(ModelError, match="does not exist"):
        load_weights(tmp_path / "missing.safetensors")
    save_file({"x": torch.zeros(2)}, str(tmp_path / "foreign.safetensors"))
    with pytest.raises(ModelError, match="not a FunArt predictor checkpoint"):
        load_weights(tmp_path / "foreign.safetensors")
    # right metadata, wrong tensors
    model = FunArtPredictor(tiny_cfg)
    sd = {k: v.clone() for k, v in model.state_dict().items()}
    sd["decoder.query_feat.weight"] = torch.zeros(3, 3)
    meta = {"format": "funart.predictor", "version": "1", "config": __import__("json").dumps(tiny_cfg.to_dict())}
    save_file(sd, str(tmp_path / "shape.safetensors"), metadata=meta)
    with pytest.raises(ModelError, match="decoder.query_feat.weight.*shape"):
        load_weights(tmp_path / "shape.safetensors")
    del sd["decoder.query_feat.weight"]
    save_file(sd, str(tmp_path / "missing_key.safetensors"), metadata=meta)
    with pytest.raises(ModelError, match="missing decoder.query_feat.weight, unexpected"):
        load_weights(tmp_path / "missing_key.safetensors")


def test_checkpoint_of_another_config_is_refused_even_with_the_same_name(tiny_cfg, tmp_path):
    other = dataclasses.replace(get_preset("tiny"), d_model=16)
    path = save_weights(FunArtPredictor(other), tmp_path / "w.safetensors")
    with pytest.raises(ModelError, match="d_model"):
        load_weights(path, "tiny")
