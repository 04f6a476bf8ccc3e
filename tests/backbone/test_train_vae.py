"""Native SC-VAE training: loss terms, determinism + exact resume, export, evaluation."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from funart.backbone.features import load_backbone
from funart.backbone.train_vae import (
    DataConfig,
    LossWeights,
    NativeArchitecture,
    TrainConfig,
    dataset_items,
    evaluate_reconstruction,
    learning_rate,
    sample_index,
    train,
)
from funart.errors import ConfigError
from funart.manifest import MANIFEST_NAME

TINY = NativeArchitecture(
    encoder_channels=(8, 8, 16, 16, 16),
    encoder_blocks=(0, 1, 0, 0, 1),
    decoder_channels=(16, 16, 16, 8, 8),
    decoder_blocks=(1, 0, 0, 1, 0),
    latent_channels=4,
)


def tiny_cfg(**kw) -> TrainConfig:
    base = dict(arch=TINY, resolution=16, steps=6, lr=3e-3, warmup_steps=2, checkpoint_every=2, log_every=1)
    base.update(kw)
    return TrainConfig(**base)


def test_schedule_and_data_order():
    cfg = tiny_cfg(steps=100, warmup_steps=10, lr=1.0, min_lr_ratio=0.1)
    assert learning_rate(cfg, 0) == pytest.approx(0.1) and learning_rate(cfg, 9) == pytest.approx(1.0)
    assert learning_rate(cfg, 100) == pytest.approx(0.1) and 0.1 < learning_rate(cfg, 55) < 1.0
    order = [sample_index(0, s, 5) for s in range(10)]
    assert sorted(order[:5]) == list(range(5)) and sorted(order[5:]) == list(range(5))
    assert order == [sample_index(0, s, 5) for s in range(10)]  # a function of (seed, step) only
    with pytest.raises(ConfigError, match="multiple of 16"):
        tiny_cfg(resolution=20)


def test_resume_gives_the_same_weights(tmp_path, shapes16):
    a = train(tiny_cfg(), shapes16, tmp_path / "a")
    assert a.steps_done == 6 and not a.stopped_early
    b1 = train(tiny_cfg(), shapes16, tmp_path / "b", max_steps_this_run=3)
    assert b1.stopped_early and b1.steps_done == 3
    state = json.loads((tmp_path / "b" / "checkpoint" / "state.json").read_text())
    assert state["step"] == 3 and "param_groups" in state["optimizer"]
    b2 = train(tiny_cfg(), shapes16, tmp_path / "b")
    assert b2.steps_done == 6
    wa = load_file(str(tmp_path / "a" / "checkpoint" / "model.safetensors"))
    wb = load_file(str(tmp_path / "b" / "checkpoint" / "model.safetensors"))
    assert wa.keys() == wb.keys()
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k
    # Curves: one row per step, no duplicates after the resume; CSV + PNG written.
    rows = json.loads((tmp_path / "b" / "curves.json").read_text())
    assert [r["step"] for r in rows] == list(range(6))
    assert (tmp_path / "b" / "curves.csv").read_text().startswith("step,lr,loss")
    assert (tmp_path / "b" / "curves.png").read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ConfigError, match="different config"):
        train(tiny_cfg(lr=1e-4), shapes16, tmp_path / "b")


def test_export_loads_as_backbone_and_evaluates(tmp_path, shapes16):
    res = train(tiny_cfg(steps=4), shapes16, tmp_path / "run")
    model = tmp_path / "run" / "model"
    assert sorted(p.name for p in model.iterdir()) == [
        "decoder.json", "decoder.safetensors", "encoder.json", "encoder.safetensors", MANIFEST_NAME, "training.json"
    ]
    assert all(v.dtype == torch.float16 for v in load_file(str(model / "encoder.safetensors")).values())
    bb = load_backbone(model, device="cpu")
    assert bb.kind == "custom" and bb.encoder.config.model_channels == TINY.encoder_channels
    m = evaluate_reconstruction(bb, shapes16)
    assert m["objects"] == 3 and m["voxels"] == sum(len(o.coords) for o in shapes16)
    assert 0 <= m["flags"]["f1"] <= 1 and m["flags_baseline_all_false"]["f1"] == 0.0
    assert m["flags"]["positive_rate"] == pytest.approx(np.mean(np.concatenate([o.flags for o in shapes16])))
    assert 0 < m["vertex_baseline_centre_euclid_voxels"] < 0.9
    assert set(m["predicted_structure"]) >= {"precision", "recall", "iou", "overflowed"}
    assert res.final_loss is not None and np.isfinite(res.final_loss)


def test_loss_weights_are_used(tmp_path, shapes16):
    only_kl = LossWeights(vertex_l1=0, vertex_mse=0, flag_bce=0, subdiv_bce=0, kl=1.0)
    res = train(tiny_cfg(steps=2, loss=only_kl), shapes16, tmp_path / "kl")
    assert all(r["loss"] == pytest.approx(r["kl"], rel=1e-5) for r in res.curves)


def test_dataset_plan_is_deterministic_and_disjoint(tmp_path):
    cfg = DataConfig(procgen_train=30, procgen_eval=8, procgen_eval_augmented=5)
    a, b = dataset_items(cfg), dataset_items(cfg)
    assert a == b
    train_seeds = {i["seed"] for i in a if i["split"] == "train"}
    eval_seeds = {i["seed"] for i in a if i["split"] == "eval"}
    assert len(train_seeds) == 30 and len(eval_seeds) == 13 and not train_seeds & eval_seeds
    groups = [i["group"] for i in a if i["split"] == "eval"]
    assert groups.count("procgen") == 8 and groups.count("procgen_posed") == 5
    assert len({i["name"] for i in a}) == len(a)
    assert dataset_items(DataConfig(procgen_train=30, procgen_eval=8, seed=1)) != a
