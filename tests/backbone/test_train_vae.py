"""Native SC-VAE training: loss terms, schedule, data segments, determinism + exact resume, export."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from backbone_fixtures import box_sdf, sdf_ovoxel, sphere_sdf
from funart.backbone.features import load_backbone
from funart.backbone.native import ARCHITECTURES, NativeArchitecture, get_architecture
from funart.backbone.train_vae import (
    LossWeights,
    TrainConfig,
    _update_segments,
    learning_rate,
    sample_index,
    step_resolution,
    train,
)
from funart.backbone.vae_eval import evaluate_reconstruction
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


def weights(run) -> dict[str, torch.Tensor]:
    return load_file(str(run / "checkpoint" / "model.safetensors"))


def same_weights(a, b) -> bool:
    wa, wb = weights(a), weights(b)
    return wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)


def test_schedule_and_data_order():
    cfg = tiny_cfg(steps=100, warmup_steps=10, lr=1.0, min_lr_ratio=0.1)
    assert learning_rate(cfg, 0) == pytest.approx(0.1) and learning_rate(cfg, 9) == pytest.approx(1.0)
    assert learning_rate(cfg, 100) == pytest.approx(0.1) and 0.1 < learning_rate(cfg, 55) < 1.0
    order = [sample_index(0, s, 5) for s in range(10)]
    assert sorted(order[:5]) == list(range(5)) and sorted(order[5:]) == list(range(5))
    assert order == [sample_index(0, s, 5) for s in range(10)]  # a function of (seed, step) only
    assert [sample_index(0, s, 5, segment=1) for s in range(10)] != order  # a new segment, a new order
    with pytest.raises(ConfigError, match="multiple of"):
        tiny_cfg(resolution=20)


def test_resolution_schedule():
    cfg = tiny_cfg(resolution=16, fine_resolution=32, fine_from_step=10, fine_fraction=0.5)
    assert {step_resolution(cfg, s) for s in range(10)} == {16}
    late = [step_resolution(cfg, s) for s in range(10, 400)]
    assert set(late) == {16, 32} and 0.4 < late.count(32) / len(late) < 0.6
    assert late == [step_resolution(cfg, s) for s in range(10, 400)]
    assert {step_resolution(tiny_cfg(fine_resolution=32, fine_fraction=1.0), s) for s in range(20)} == {32}


def test_architectures():
    v2 = get_architecture("v2")
    assert v2.downsample == 8 and v2.f0_channels == 64 and v2.latent_channels == 32
    assert ARCHITECTURES["v1"].downsample == 16 and ARCHITECTURES["v1"].f0_channels == 32
    with pytest.raises(ConfigError, match="unknown native SC-VAE architecture"):
        get_architecture("v9")
    with pytest.raises(ConfigError, match="levels"):
        NativeArchitecture(encoder_channels=(8, 16), decoder_channels=(16, 16, 8))


def test_segments_follow_the_data():
    segs: list[dict] = []
    assert _update_segments(segs, ["a", "b"], 0)
    assert not _update_segments(segs, ["a", "b"], 10)
    assert _update_segments(segs, ["a", "b", "c"], 20)
    assert [(s["from_step"], s["count"]) for s in segs] == [(0, 2), (20, 3)]
    assert "names" not in segs[0] and segs[1]["names"] == ["a", "b", "c"] and segs[1]["added"] == 1
    assert _update_segments(segs, ["a", "c"], 20)  # changed again before a step was taken: replaced
    assert [(s["from_step"], s["count"]) for s in segs] == [(0, 2), (20, 2)]


def test_resume_gives_the_same_weights(tmp_path, shapes16):
    a = train(tiny_cfg(), shapes16, tmp_path / "a")
    assert a.steps_done == 6 and not a.stopped_early
    b1 = train(tiny_cfg(), shapes16, tmp_path / "b", max_steps_this_run=3)
    assert b1.stopped_early and b1.steps_done == 3
    state = json.loads((tmp_path / "b" / "checkpoint" / "state.json").read_text())
    assert state["step"] == 3 and "param_groups" in state["optimizer"]
    assert state["data_segments"] == [{"from_step": 0, "count": 3, "names": ["mem0", "mem1", "mem2"]}]
    b2 = train(tiny_cfg(), shapes16, tmp_path / "b")
    assert b2.steps_done == 6
    assert same_weights(tmp_path / "a", tmp_path / "b")
    # Curves: one row per step, no duplicates after the resume; CSV + PNG written.
    rows = json.loads((tmp_path / "b" / "curves.json").read_text())
    assert [r["step"] for r in rows] == list(range(6))
    assert (tmp_path / "b" / "curves.csv").read_text().startswith("step,lr,resolution")
    assert (tmp_path / "b" / "curves.png").read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ConfigError, match="different config"):
        train(tiny_cfg(lr=1e-4), shapes16, tmp_path / "b")


def test_resume_with_more_steps_and_grown_data(tmp_path, shapes16):
    """More steps stretch the schedule (recorded in the history); more data starts a segment."""
    train(tiny_cfg(steps=4), shapes16[:2], tmp_path / "r")
    res = train(tiny_cfg(steps=6), shapes16, tmp_path / "r")
    assert res.steps_done == 6
    state = json.loads((tmp_path / "r" / "checkpoint" / "state.json").read_text())
    assert [(s["from_step"], s["count"]) for s in state["data_segments"]] == [(0, 2), (4, 3)]
    assert state["history"] == [{"step": 4, "changed": {"steps": [4, 6]}}]
    # the same history replayed from a mid-run checkpoint gives the same weights
    train(tiny_cfg(steps=4), shapes16[:2], tmp_path / "s")
    train(tiny_cfg(steps=6), shapes16, tmp_path / "s", max_steps_this_run=1)
    train(tiny_cfg(steps=6), shapes16, tmp_path / "s")
    assert same_weights(tmp_path / "r", tmp_path / "s")


def test_fine_phase_runs_and_changes_only_before_it_starts(tmp_path, shapes16):
    shapes32 = [sdf_ovoxel(sphere_sdf(radius=0.3), 32), sdf_ovoxel(box_sdf(half=(0.35, 0.2, 0.3)), 32), shapes16[2]]
    data = {16: shapes16, 32: shapes32[:2] + [sdf_ovoxel(box_sdf(half=(0.4, 0.3, 0.1)), 32)]}
    cfg = tiny_cfg(steps=8, fine_resolution=32, fine_from_step=4, fine_fraction=1.0, max_fine_voxels=10**6)
    train(cfg, data, tmp_path / "f", max_steps_this_run=2)
    later = tiny_cfg(steps=8, fine_resolution=32, fine_from_step=5, fine_fraction=1.0, max_fine_voxels=10**6)
    res = train(later, data, tmp_path / "f")  # the phase had not started: accepted
    rows = json.loads((tmp_path / "f" / "curves.json").read_text())
    assert res.steps_done == 8 and [r["resolution"] for r in rows] == [16] * 5 + [32] * 3
    with pytest.raises(ConfigError, match="fine-resolution phase"):
        train(tiny_cfg(steps=9, fine_resolution=32, fine_from_step=5, fine_fraction=0.5, max_fine_voxels=10**6), data, tmp_path / "f")
    # an object too large at the fine resolution runs at the base one
    small = tiny_cfg(steps=3, fine_resolution=32, fine_fraction=1.0, max_fine_voxels=1)
    train(small, data, tmp_path / "g")
    assert {r["resolution"] for r in json.loads((tmp_path / "g" / "curves.json").read_text())} == {16}


def test_export_loads_as_backbone_and_evaluates(tmp_path, shapes16):
    res = train(tiny_cfg(steps=4, export_every=2), shapes16, tmp_path / "run", eval_ovoxels=shapes16[:1])
    model = tmp_path / "run" / "model"
    assert sorted(p.name for p in model.iterdir()) == [
        "decoder.json", "decoder.safetensors", "encoder.json", "encoder.safetensors", MANIFEST_NAME, "training.json"
    ]
    assert sorted(p.name for p in (tmp_path / "run" / "snapshots").iterdir()) == ["step_000002", "step_000004"]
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


def test_eval_curves(tmp_path, shapes16):
    train(tiny_cfg(steps=4, eval_every=2), shapes16, tmp_path / "e", eval_ovoxels=shapes16[:2])
    rows = json.loads((tmp_path / "e" / "eval" / "curves.json").read_text())
    assert [r["step"] for r in rows] == [2, 4]
    assert all(0 <= r["flag_f1"] <= 1 and r["vertex_centre_euclid"] > 0 for r in rows)


def test_loss_weights_are_used(tmp_path, shapes16):
    only_kl = LossWeights(vertex_l1=0, vertex_mse=0, flag_bce=0, subdiv_bce=0, kl=1.0)
    res = train(tiny_cfg(steps=2, loss=only_kl), shapes16, tmp_path / "kl")
    assert all(r["loss"] == pytest.approx(r["kl"], rel=1e-5) for r in res.curves)


def test_progress_counts_steps_on_a_terminal_only(tmp_path, shapes16, terminal):
    train(tiny_cfg(steps=2), shapes16, tmp_path / "a")
    assert terminal.text() == ""
    train(tiny_cfg(steps=3), shapes16, tmp_path / "a", progress=True)  # resumed at step 2
    drawn = terminal.text()
    assert "train" in drawn and "3/3" in drawn and "loss" in drawn
