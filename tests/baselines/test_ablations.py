"""The ablation switches are real: each changes what the model computes or how it is trained."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from _helpers import benchmark_script
from funart.baselines.ablations import VARIANTS, get_variant, recon_example, svd_axes
from funart.errors import ConfigError
from funart.model.config import get_preset
from funart.model.predictor import FunArtPredictor
from funart.model.tokens import TokenBatch
from funart.scene import ArticulatedObject, Grounding, Joint, Part, Scores


def _batch(seed: int = 0, cfg=None) -> TokenBatch:
    cfg = cfg or get_preset("tiny")
    g = torch.Generator().manual_seed(seed)
    N, L = cfg.num_surface_tokens, cfg.num_latent_tokens
    return TokenBatch(torch.randn(1, N, cfg.f0_dim, generator=g), torch.rand(1, N, 3, generator=g) - 0.5,
                      torch.randn(1, L, cfg.z_dim, generator=g), torch.rand(1, L, 3, generator=g) - 0.5)


def test_registry_covers_the_seed_ablations():
    names = [v.name for v in VARIANTS]
    assert names == ["full", "funusd", "f0_only", "svd_axis", "absolute_origin", "no_cardinal", "no_motion_warmup", "no_recon_training"]
    from funart.model.losses import LossWeights
    from funart.train.config import TrainConfig

    assert get_variant("no_cardinal").loss_weights(LossWeights()).cardinal == 0.0
    assert get_variant("no_motion_warmup").train_config(TrainConfig()).motion_warmup_epochs == 0.0
    assert get_variant("f0_only").model_config(get_preset("tiny")).use_latent_tokens is False
    assert not get_variant("no_recon_training").recon_training and get_variant("full").recon_training
    with pytest.raises(ConfigError, match="available"):
        get_variant("nope")


def test_f0_only_ignores_latents_and_full_does_not():
    batch = _batch()
    other = dataclasses.replace(batch, z=batch.z + 3.0)
    for use_latent, same in ((False, True), (True, False)):
        torch.manual_seed(0)
        model = FunArtPredictor(dataclasses.replace(get_preset("tiny"), use_latent_tokens=use_latent)).eval()
        with torch.no_grad():
            a, b = model(batch).final.class_logits, model(other).final.class_logits
        assert torch.allclose(a, b) == same


def test_absolute_origin_drops_the_mask_centroid():
    batch = _batch(1)
    outs = {}
    for mode in ("centroid_offset", "absolute"):
        torch.manual_seed(0)
        model = FunArtPredictor(dataclasses.replace(get_preset("tiny"), origin_mode=mode)).eval()
        last = model.decoder.heads.origin_head.layers[-1]
        torch.nn.init.zeros_(last.weight), torch.nn.init.zeros_(last.bias)
        with torch.no_grad():
            outs[mode] = model(batch).final.origin
    assert torch.count_nonzero(outs["absolute"]) == 0  # the head alone (zeroed)
    assert outs["centroid_offset"].abs().max() > 1e-3  # the soft-mask centroid of the tokens
    with pytest.raises(ConfigError, match="origin_mode"):
        dataclasses.replace(get_preset("tiny"), origin_mode="relative")


def test_svd_axes_of_a_door_and_a_drawer():
    rng = np.random.default_rng(0)
    door = np.column_stack([rng.uniform(-0.2, 0.2, 200), rng.uniform(-0.01, 0.01, 200), rng.uniform(0, 0.8, 200)])  # tall slab
    drawer = np.column_stack([rng.uniform(-0.3, 0.3, 200), rng.uniform(-0.01, 0.01, 200), rng.uniform(0.9, 1.1, 200)])
    cells = np.concatenate([door, drawer])
    parts = [
        Part("door0", "door", Joint("revolute", (1, 0, 0), (0.2, 0, 0.4), 0.0, 1.5), grounding=Grounding.from_points(door, np.arange(200), "ovoxel"), scores=Scores(predictor=0.5)),
        Part("drawer0", "drawer", Joint("prismatic", (0, 0, -1), (0, 0, 1), 0.0, 0.3), grounding=Grounding.from_points(drawer, np.arange(200, 400), "ovoxel"), scores=Scores(predictor=0.5)),
    ]
    pred = ArticulatedObject("p", "cabinet", parts=parts)
    out = svd_axes(pred, cells)
    assert abs(out.part("door0").joint.axis[2]) > 0.99  # along the door's long side (vertical)
    assert abs(out.part("drawer0").joint.axis[1]) > 0.99  # the front's normal
    assert out.part("door0").joint.origin == pred.part("door0").joint.origin and pred.part("door0").joint.axis == (1.0, 0.0, 0.0)


def test_reconstructed_example_kinematics_in_the_canonical_frame():
    pytest.importorskip("funart.backbone")
    from funart.backbone import FeatureExtractor, backbone_from_modules, build_decoder, build_encoder
    from funart.backbone.scvae_config import tiny_configs
    from funart.geometry import make_transform, rotation_about_axis
    from funart.model.config import ROTATIONAL
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel
    from funart.procgen import generate_object

    enc, dec = tiny_configs()
    torch.manual_seed(0)
    fx = FeatureExtractor(backbone_from_modules(build_encoder(enc), build_decoder(dec)))
    obj = generate_object("wall_cabinet", 100000)
    obj.T_world_obj = make_transform(rotation_about_axis((0, 0, 1), np.pi / 2), (3.0, 1.0, 1.4))
    ov = mesh_to_ovoxel(obj.mesh_at().apply_transform(obj.T_world_obj), config=MeshToOVoxelConfig(resolution=32))  # world-frame stand-in
    ex, labels = recon_example("w", ov, obj, fx)
    R = obj.T_world_obj[:3, :3]
    door = next(i for i, p in enumerate(obj.parts) if p.kind == "rotational")
    g = [i for i, p in enumerate(obj.parts) if p.kind != "fixed"].index(door)
    assert ex.instances.classes[g] == ROTATIONAL
    np.testing.assert_allclose(ex.instances.axis[g], R @ obj.parts[door].joint.axis_array, atol=1e-9)
    world_origin = R @ obj.parts[door].joint.origin_array + obj.T_world_obj[:3, 3]
    np.testing.assert_allclose(ex.instances.origin[g], ov.canonical.forward(world_origin[None])[0], atol=1e-9)
    assert ((ex.part_instance == g) == (labels.part == door + 1)).all() and (ex.part_instance == g).any()


def test_funusd_encoder_trains_and_predicts():
    pytest.importorskip("funart.backbone")
    from funart.baselines.funusd import EncoderConfig, FunUSDExtractor, make_example, train_funusd
    from funart.eval.convert import gt_object_ovoxel
    from funart.model.inference import InferenceConfig, PartPredictor
    from funart.model.losses import LossWeights
    from funart.pipeline.methods import DecoderMethod
    from funart.pipeline.predict import predict_ovoxel
    from funart.ovoxel import transfer_labels
    from funart.procgen import generate_object
    from funart.train.build import instances_from_labels
    from funart.train.config import TrainConfig

    cfg = get_preset("tiny")
    examples = []
    for cat in ("base_cabinet", "drawer_chest"):
        obj = generate_object(cat, 0)
        ov = gt_object_ovoxel(obj, 16)
        lab = transfer_labels(ov, obj, 2 * ov.voxel_size_m)
        inst, pi, fi = instances_from_labels(obj, lab.part, lab.fie, ov.canonical)
        examples.append(make_example(cat, ov, inst, pi, fi, cfg, stride=4))
    from funart.baselines.funusd import PlainSparseEncoder

    train_cfg = TrainConfig(epochs=4, batch_size=2, lr=1e-3, warmup_steps=1, motion_warmup_epochs=0.0, device="cpu")
    enc_cfg = EncoderConfig(width=8, depth=1, latent_stride=4)
    torch.manual_seed(train_cfg.seed)
    init = PlainSparseEncoder(cfg.f0_dim, cfg.z_dim, enc_cfg).state_dict()  # train_funusd seeds the same way
    encoder, model, history = train_funusd(examples, cfg, train_cfg, LossWeights(), enc_cfg)
    assert len(history) == 4 and all(np.isfinite(h["train_total"]) for h in history)
    assert history[-1]["train_total"] < history[0]["train_total"]
    assert not torch.equal(init["stem.weight"], encoder.state_dict()["stem.weight"])  # trained, not frozen
    pred = predict_ovoxel(DecoderMethod(PartPredictor(model, "cpu", InferenceConfig(min_score=0.0)), FunUSDExtractor(encoder)), ov, "obj", "drawer_chest")
    assert pred.obj.extras["prediction"]["status"] == "ok"


def _ablations_script():
    return benchmark_script("ablations")


def test_cached_examples_and_the_equal_step_budget(tmp_path):
    """--examples reads funart train's cached examples (rc_* = reconstructed); --steps gives every
    variant the same number of optimiser steps, whatever its number of examples."""
    from funart.model.losses import LossWeights
    from funart.train.config import TrainConfig
    from funart.train.store import write_example
    from funart.train.synthetic import synthetic_examples

    mod = _ablations_script()
    from functools import partial

    from funart.train.fit import SelectionTrainer, selections_in
    from funart.train.prepare import write_selection

    cfg = get_preset("tiny")
    folder = tmp_path / "examples" / "train"
    folder.mkdir(parents=True)
    for k, ex in enumerate(synthetic_examples(6, 0, f0_dim=cfg.f0_dim, z_dim=cfg.z_dim, n_points=160, n_latent=24)):
        ex = dataclasses.replace(ex, name=f"{'rc' if k < 2 else 'pg'}_{k}")
        write_example(folder / f"{ex.name}.npz", ex)
        write_selection(folder / f"{ex.name}.sel.npz", ex, dataclasses.replace(cfg, num_surface_tokens=2 * cfg.num_surface_tokens))
    data = mod.cached_data(tmp_path, cfg, 64)
    assert sorted(d.route for d in data) == ["mesh"] * 4 + ["tsdf"] * 2
    assert all(d.ov is None and len(d.surface_index) == cfg.num_surface_tokens for d in data)  # the prefix of the 2N cache
    trainer = partial(SelectionTrainer, selections=selections_in(tmp_path, ["train"]))
    tc = TrainConfig(epochs=1, batch_size=2, motion_warmup_epochs=5.0, plot_every=100, device="cpu")
    _, _, full = mod.train_variant(get_variant("full"), data, cfg, tc, LossWeights(), tmp_path / "a", None, steps=5, trainer_class=trainer)
    _, _, gt_only = mod.train_variant(get_variant("no_recon_training"), data, cfg, tc, LossWeights(), tmp_path / "b", None, steps=5, trainer_class=trainer)
    assert (full["examples"], full["examples_tsdf"], full["epochs"]) == (6, 2, 2)  # ceil(5 / 3 batches)
    assert (gt_only["examples"], gt_only["examples_tsdf"], gt_only["epochs"]) == (4, 0, 3)  # ceil(5 / 2 batches)
    # the motion warm-up keeps its share of the steps: 5 epochs of the 6-example set = 7.5 of the 4-example set
    assert (full["motion_warmup_epochs"], gt_only["motion_warmup_epochs"]) == (5.0, 7.5)
    with pytest.raises(SystemExit):
        mod.main(["--steps", "0"])
    small = tmp_path / "examples" / "train" / "pg_5.sel.npz"
    write_selection(small, data[-1].example, dataclasses.replace(cfg, num_surface_tokens=cfg.num_surface_tokens // 2))
    with pytest.raises(ConfigError, match="pg_5.sel.npz: cached selection"):
        mod.cached_data(tmp_path, cfg, 64)
    with pytest.raises(ConfigError, match="no training examples"):
        mod.train_variant(get_variant("funusd"), data, cfg, tc, LossWeights(), tmp_path / "c", None, steps=5)  # no O-Voxels stored


@pytest.mark.slow
def test_ablation_runner_smoke(tmp_path):
    mod = _ablations_script()
    assert mod.main(["--smoke", "--variants", "full,svd_axis,no_cardinal", "--out", str(tmp_path), "--quiet"]) == 0
    data = json.loads((tmp_path / "ablations.json").read_text())
    assert [r["variant"] for r in data["variants"]] == ["full", "svd_axis", "no_cardinal"]
    assert data["variants"][1]["training"]["reused"] == "full"
    assert all(any(k.endswith("/ gt-objects") for k in r["results"]) for r in data["variants"])
    assert "| no_cardinal |" in (tmp_path / "ablations.md").read_text()
