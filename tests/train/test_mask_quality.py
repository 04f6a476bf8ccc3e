"""funart.train.mask_quality on synthetic examples with a tiny random-weight decoder."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from funart.model.config import MOVABLE_CLASSES, get_preset
from funart.model.decoding import InferenceConfig
from funart.model.inference import PartPredictor
from funart.model.predictor import FunArtPredictor
from funart.train.mask_quality import example_mask_quality, summarise
from funart.train.synthetic import synthetic_example


@pytest.fixture(scope="module")
def setup():
    torch.manual_seed(0)
    cfg = get_preset("tiny")
    model = FunArtPredictor(cfg)
    ex = synthetic_example(np.random.default_rng(3), "syn", f0_dim=cfg.f0_dim, z_dim=cfg.z_dim, n_points=300, n_latent=32)
    return model, ex


def test_one_row_per_movable_part_and_bounds(setup):
    model, ex = setup
    rows = example_mask_quality(PartPredictor(model, "cpu", InferenceConfig(min_score=0.0, min_mask_tokens=1)), ex)
    assert len(rows) == int(np.isin(ex.instances.classes, MOVABLE_CLASSES).sum()) > 0
    for r in rows:
        assert r.cells == int((ex.part_instance == r.instance).sum())
        assert 0.0 <= r.best_kept <= r.best_query <= 1.0
        assert 0.0 <= r.oracle <= 1.0 and 0.0 <= r.precision <= 1.0 and 0.0 <= r.recall <= 1.0


def test_oracle_is_exact_when_every_cell_is_a_token(setup):
    model, ex = setup
    full = example_mask_quality(PartPredictor(model, "cpu"), ex, num_surface=ex.tokens.num_surface)
    few = example_mask_quality(PartPredictor(model, "cpu"), ex, num_surface=16)
    assert [r.oracle for r in full] == pytest.approx([1.0] * len(full))
    assert min(r.oracle for r in few) < 1.0  # 16 tokens cannot draw the part boundaries exactly


def test_nothing_kept_gives_zero_kept_iou(setup):
    model, ex = setup
    rows = example_mask_quality(PartPredictor(model, "cpu", InferenceConfig(min_score=1.0)), ex)
    assert all(r.best_kept == 0.0 for r in rows)
    s = summarise(rows)
    assert s.parts == len(rows) and s.above_50["best_kept"] == 0
    assert s.mean["best_query"] == pytest.approx(np.mean([r.best_query for r in rows]))


def test_superpoint_oracle_and_pooled_masks(setup):
    from funart.model.superpoints import SuperpointConfig

    model, ex = setup
    plain = example_mask_quality(PartPredictor(model, "cpu", InferenceConfig(min_score=0.0, superpoints=None)), ex)
    assert all(0.0 <= r.superpoint_oracle <= 1.0 for r in plain)
    # one cell per superpoint: pooling changes nothing and the superpoint oracle is exact
    single = InferenceConfig(min_score=0.0, superpoints=SuperpointConfig(k=0.0, min_size=0.0, grid=512))
    rows = example_mask_quality(PartPredictor(model, "cpu", single), ex)
    assert [r.superpoint_oracle for r in rows] == pytest.approx([1.0] * len(rows))
    assert [r.best_query for r in rows] == pytest.approx([r.best_query for r in plain])
    # one superpoint for the whole object: a part's mask is all or nothing
    whole = InferenceConfig(min_score=0.0, superpoints=SuperpointConfig(min_size=0.999))
    for r in example_mask_quality(PartPredictor(model, "cpu", whole), ex):
        assert r.best_query in (0.0, pytest.approx(r.cells / ex.tokens.num_surface))
