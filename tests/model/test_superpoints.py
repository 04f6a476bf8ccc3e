"""Superpoints: geometric over-segmentation of O-Voxel cells and superpoint-pooled decoder masks."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from funart.errors import ConfigError
from funart.model.decoding import InferenceConfig
from funart.model.inference import PartPredictor
from funart.model.predictor import FunArtPredictor
from funart.model.superpoints import SuperpointConfig, pool_cell_probs, superpoints
from funart.model.tokens import ObjectTokens


def box_cells(R: int = 24, half=(0.4, 0.25, 0.3)) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres of a box's surface shell on an R^3 grid over the canonical cube, and each
    cell's face (0..5: -x, +x, -y, +y, -z, +z; the first matching face for edge cells)."""
    c = (np.arange(R) + 0.5) / R - 0.5
    g = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
    half = np.asarray(half)
    inside = np.all(np.abs(g) <= half, 1)
    near = np.abs(np.abs(g) - half) < 0.5 / R
    shell = inside & near.any(1)
    pts = g[shell]
    face = np.full(len(pts), -1)
    for a in range(3):
        for s, sign in enumerate((-1.0, 1.0)):
            hit = (face < 0) & (np.abs(pts[:, a] - sign * half[a]) < 0.5 / R)
            face[hit] = 2 * a + s
    return pts, face


def test_superpoints_do_not_cross_the_faces_of_a_box():
    pts, face = box_cells()
    labels = superpoints(pts, SuperpointConfig(grid=24))
    assert 6 <= labels.max() + 1 <= 40  # an over-segmentation, not one segment per cell
    purity = [np.bincount(face[labels == s]).max() / np.sum(labels == s) for s in range(labels.max() + 1)]
    sizes = np.bincount(labels)
    assert np.average(purity, weights=sizes) > 0.9  # only edge cells (shared by two faces) may mix
    assert set(np.unique(labels)) == set(range(labels.max() + 1))


def test_superpoints_are_deterministic_and_resolution_free():
    pts, _ = box_cells()
    a = superpoints(pts, SuperpointConfig(grid=24))
    np.testing.assert_array_equal(a, superpoints(pts.copy(), SuperpointConfig(grid=24)))
    coarse = superpoints(pts, SuperpointConfig(grid=12))  # pooled to a coarser lattice first
    assert len(coarse) == len(pts)
    # cells sharing a lattice point share a superpoint
    key = np.floor((pts + 0.5) * 12).astype(int)
    _, lattice = np.unique(key, axis=0, return_inverse=True)
    for lp in np.unique(lattice)[:50]:
        assert len(np.unique(coarse[lattice.reshape(-1) == lp])) == 1
    assert len(superpoints(np.zeros((0, 3)))) == 0


def test_pooling_gives_each_cell_its_superpoint_mean():
    labels = np.array([0, 0, 0, 1, 1, 2])
    probs = np.array([[0.9, 0.8, 0.1, 0.2, 0.3, 0.7]])
    np.testing.assert_allclose(pool_cell_probs(probs, labels), [[0.6, 0.6, 0.6, 0.25, 0.25, 0.7]])
    with pytest.raises(ValueError, match="superpoint ids"):
        pool_cell_probs(probs, labels[:5])


def test_pooling_repairs_a_noisy_face_mask():
    pts, face = box_cells()
    gt = face == 1
    rng = np.random.default_rng(0)
    noisy = np.where(rng.random(len(pts)) < 0.3, ~gt, gt).astype(float)  # 30 % of the cells flipped
    pooled = pool_cell_probs(noisy[None], superpoints(pts, SuperpointConfig(grid=24)))[0] > 0.5
    iou = lambda m: (m & gt).sum() / (m | gt).sum()  # noqa: E731
    assert iou(noisy > 0.5) < 0.6
    assert iou(pooled) > 0.9


@pytest.mark.parametrize("bad", [dict(k=-1.0), dict(min_size=1.5), dict(neighbours=2), dict(grid=True), dict(k="a"), dict(neighbours=16)])
def test_bad_superpoint_settings_are_refused(bad):
    with pytest.raises(ConfigError, match="SuperpointConfig"):
        SuperpointConfig(**bad)


def test_inference_config_takes_superpoints_as_config_dict_or_none():
    assert InferenceConfig(superpoints={"k": 1e-3}).superpoints == SuperpointConfig(k=1e-3)
    assert InferenceConfig(superpoints=None).superpoints is None
    with pytest.raises(ConfigError, match="InferenceConfig.superpoints"):
        InferenceConfig(superpoints="yes")
    with pytest.raises(ConfigError, match="InferenceConfig.superpoints"):
        InferenceConfig(superpoints={"size": 3})


def test_pooled_predictions_are_unions_of_superpoints(tiny_cfg):
    torch.manual_seed(0)
    pts, _ = box_cells()
    rng = np.random.default_rng(0)
    tokens = ObjectTokens(rng.normal(size=(len(pts), tiny_cfg.f0_dim)), pts, rng.normal(size=(12, tiny_cfg.z_dim)), rng.uniform(-0.5, 0.5, (12, 3)))
    sp = SuperpointConfig(grid=24)
    model = FunArtPredictor(tiny_cfg)
    pooled = PartPredictor(model, "cpu", InferenceConfig(min_score=0.0, min_mask_tokens=1, nms_iou=None, superpoints=sp))
    plain = PartPredictor(model, "cpu", InferenceConfig(min_score=0.0, min_mask_tokens=1, nms_iou=None, superpoints=None))
    labels = superpoints(tokens.target_pos, sp)
    obj = pooled.predict(tokens, "box", "cabinet")
    assert obj.extras["prediction"]["superpoints"] == labels.max() + 1
    masks = [p.grounding.mask for p in obj.parts] + [f.grounding.mask for _, f in obj.all_fies]
    assert masks
    for mask in masks:
        inside = np.zeros(len(pts), bool)
        inside[mask] = True
        for s in np.unique(labels[inside]):
            assert inside[labels == s].all()  # every superpoint is wholly in or out
    qm = pooled.query_masks(tokens)
    np.testing.assert_allclose(qm.cell_probs, pool_cell_probs(plain.query_masks(tokens).cell_probs, labels))


def test_the_decoder_alone_pools_by_default_and_the_merge_does_not(tmp_path):
    """``funart predict`` / ``funart run`` load DecoderMethod: --decoder-only pools, the merged default
    keeps the nearest-token masks its weights were fitted on, and an explicit config is kept."""
    pytest.importorskip("funart.backbone")
    from _helpers import tiny_random_model

    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel
    from funart.pipeline.methods import DecoderMethod
    from funart.procgen import generate_object

    bb, weights = tiny_random_model(tmp_path / "w")
    alone = DecoderMethod.load(weights, str(bb), "tiny", "cpu", decoder_only=True)
    merged = DecoderMethod.load(weights, str(bb), "tiny", "cpu", extractor=alone.extractor)
    assert alone.predictor.config.superpoints == SuperpointConfig() and merged.predictor.config.superpoints is None
    assert alone.describe()["superpoints"] == {f: getattr(SuperpointConfig(), f) for f in ("k", "min_size", "neighbours", "normal_neighbours", "grid")}
    explicit = DecoderMethod.load(weights, str(bb), "tiny", "cpu", decoder_only=True, inference=InferenceConfig(superpoints=None), extractor=alone.extractor)
    assert explicit.predictor.config.superpoints is None
    ov = mesh_to_ovoxel(generate_object("base_cabinet", seed=1).mesh_at(), config=MeshToOVoxelConfig(resolution=32))
    obj = DecoderMethod.load(weights, str(bb), "tiny", "cpu", decoder_only=True, min_score=0.0, extractor=alone.extractor).predict(ov, "o", "base_cabinet")
    assert obj.extras["prediction"]["superpoints"] > 1
