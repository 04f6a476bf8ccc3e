"""Linear probes and FIE token coverage (funart.backbone.probe), and the comparison report."""

from __future__ import annotations

import numpy as np
import pytest

from backbone_fixtures import tiny_decoder_config, tiny_encoder_config
from funart.backbone.probe import (
    LabelledObject,
    average_precision,
    fie_token_coverage,
    fit_logistic,
    predict_logistic,
    probe_scores,
    raw_features,
    roc_auc,
    run_probe,
)
from funart.backbone.report import markdown
from funart.backbone.scvae import build_decoder, build_encoder
from funart.backbone.vae_checkpoint import export_model
from funart.errors import InputError


def test_average_precision_and_auc():
    y = np.array([1, 0, 1, 0])
    p = np.array([0.9, 0.8, 0.7, 0.1])
    assert average_precision(y, p) == pytest.approx(0.5 * 1.0 + 0.5 * 2 / 3)
    assert roc_auc(y, p) == pytest.approx(0.75)
    flat = np.full(4, 0.3)
    assert roc_auc(y, flat) == pytest.approx(0.5) and average_precision(y, flat) == pytest.approx(0.5)
    assert np.isnan(roc_auc(np.ones(3), np.arange(3.0))) and np.isnan(average_precision(np.zeros(3), np.arange(3.0)))


def test_logistic_probe_separates_a_separable_task():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 3))
    y = x[:, 0] + 0.3 * x[:, 1] > 0.8  # unbalanced, linearly separable
    model = fit_logistic(x[:300], y[:300])
    s = probe_scores(y[300:], predict_logistic(model, x[300:]))
    assert s["auc"] > 0.99 and s["ap"] > 0.95 and s["balanced_accuracy"] > 0.9 and s["voxels"] == 100
    with pytest.raises(InputError, match="all 1"):
        fit_logistic(x, np.ones(len(x), bool))


@pytest.fixture(scope="module")
def labelled_cabinets():
    """Procedural cabinets with handles at R = 32, labelled from their GT object."""
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel, transfer_labels
    from funart.procgen import generate_object

    out = []
    for seed in range(4):
        obj = generate_object("base_cabinet", seed)
        ov = mesh_to_ovoxel(obj.mesh_at(), config=MeshToOVoxelConfig(resolution=32))
        lab = transfer_labels(ov, obj, max(0.03, 2 * ov.voxel_size_m))
        part = np.asarray(lab.part)
        movable = np.array([False] + [p.kind != "fixed" for p in obj.parts])[np.clip(part, 0, None)] & (part >= 0)
        out.append(LabelledObject(f"c{seed}", "pm_val", ov, movable, np.asarray(lab.fie) >= 0, np.asarray(lab.fie, np.int32), part >= 0))
    assert all(o.movable.any() and o.fie.any() for o in out)
    return out


def test_probe_and_coverage_run_on_labelled_objects(tmp_path, labelled_cabinets):
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    export_model(tmp_path / "tiny", build_encoder(tiny_encoder_config()), build_decoder(tiny_decoder_config(resolution=32)))
    train, ev = labelled_cabinets[:3], labelled_cabinets[3:]
    assert raw_features(train[0].ovoxel).shape == (len(train[0].ovoxel.coords), 9)
    res = run_probe(train, {"pm_val": ev}, {"raw": "raw", "tiny": str(tmp_path / "tiny")}, max_train_voxels_per_object=500)
    assert res["raw"]["channels"] == 9 and res["tiny"]["channels"] == 8
    for label in ("raw", "tiny"):
        for task in ("movable", "fie"):
            s = res[label][task]["pm_val"]
            assert 0 <= s["ap"] <= 1 and 0 <= s["auc"] <= 1 and s["voxels"] == int(ev[0].valid.sum())
            assert res[label][task]["train"]["voxels"] <= 1500
    cov = fie_token_coverage(ev, str(tmp_path / "tiny"), surface_budgets=(64,), latent_budgets=(8, None))
    t = cov["table"]
    assert set(t) == {"surface_N64", "latent_L8", "latent_all"}
    n_fies = len(np.unique(ev[0].fie_id[ev[0].fie_id >= 0]))
    assert all(v["fies"] == n_fies and 0 <= v["frac_ge3"] <= v["frac_ge1"] <= 1 for v in t.values())
    assert t["latent_all"]["frac_ge1"] == 1.0  # every FIE voxel lies in some Z token's cell
    md = markdown({"data": "d", "backbones": {}, "reconstruction": {},
                   "probes": {"32": {"train_objects": 3, "eval_objects": {"pm_val": 1}, "probe": res, "coverage": {"tiny": {"pm_val": cov}}}}})
    assert "| raw | 9 |" in md and "| tiny | pm-val GT |" in md
