"""Token selection: farthest-point sampling and ObjectTokens validation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from funart.errors import ModelError
from funart.model.tokens import ObjectTokens, collate_tokens, farthest_point_sampling, random_token_selection, select_tokens

from .helpers import box_shell_points


def test_fps_is_deterministic_and_order_independent():
    pts = box_shell_points(500, seed=1)
    a = farthest_point_sampling(torch.from_numpy(pts), 64).numpy()
    b = farthest_point_sampling(torch.from_numpy(pts), 64).numpy()
    np.testing.assert_array_equal(a, b)
    assert len(np.unique(a)) == 64
    perm = np.random.default_rng(0).permutation(len(pts))
    c = farthest_point_sampling(torch.from_numpy(pts[perm]), 64).numpy()
    np.testing.assert_array_equal(perm[c], a)  # same points chosen, whatever the input order


def test_fps_spreads_samples():
    pts = box_shell_points(2000, seed=2)
    idx = farthest_point_sampling(torch.from_numpy(pts), 100).numpy()
    rnd = np.random.default_rng(0).choice(len(pts), 100, replace=False)

    def coverage(sel):  # largest distance of any point to its nearest sample
        d = np.linalg.norm(pts[:, None] - pts[sel][None], axis=-1).min(1)
        return d.max()

    assert coverage(idx) < 0.7 * coverage(rnd)
    # the first sample is the point farthest from the centroid
    assert idx[0] == np.argmax(np.linalg.norm(pts - pts.mean(0), axis=1))


def test_fps_repeats_when_asked_for_more_than_exist():
    pts = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    idx = farthest_point_sampling(pts, 7).tolist()
    assert sorted(idx[:3]) == [0, 1, 2] and idx[3:] == idx[:3] + idx[:1]


def test_select_and_collate():
    rng = np.random.default_rng(0)
    pts = box_shell_points(300)
    tokens = ObjectTokens(rng.normal(size=(300, 8)), pts, rng.normal(size=(20, 4)), rng.uniform(-0.5, 0.5, (20, 3)))
    sel = select_tokens(tokens, 64, 16)
    np.testing.assert_array_equal(sel.f0_pos, tokens.f0_pos[sel.surface_index])
    batch = collate_tokens([sel, sel])
    assert batch.f0.shape == (2, 64, 8) and batch.z.shape == (2, 16, 4)


def test_fps_from_a_given_start():
    pts = box_shell_points(500, seed=1)
    idx = farthest_point_sampling(torch.from_numpy(pts), 32, start=7).numpy()
    assert idx[0] == 7 and len(np.unique(idx)) == 32
    with pytest.raises(ModelError, match="start must be in 0..499"):
        farthest_point_sampling(torch.from_numpy(pts), 32, start=500)


def test_random_token_selection_draws_spread_out_varied_tokens():
    rng = np.random.default_rng(0)
    pts = box_shell_points(3000, seed=3)
    tokens = ObjectTokens(rng.normal(size=(3000, 8)), pts, rng.normal(size=(20, 4)), rng.uniform(-0.5, 0.5, (20, 3)))
    a = random_token_selection(tokens, 100, 16, np.random.default_rng(1))
    b = random_token_selection(tokens, 100, 16, np.random.default_rng(2))
    again = random_token_selection(tokens, 100, 16, np.random.default_rng(1))
    np.testing.assert_array_equal(a.surface_index, again.surface_index)  # deterministic given the generator
    assert len(np.unique(a.surface_index)) == 100 and len(np.unique(a.latent_index)) == 16
    assert len(np.intersect1d(a.surface_index, b.surface_index)) < 50  # another draw, other tokens
    np.testing.assert_array_equal(a.f0, tokens.f0[a.surface_index])
    np.testing.assert_array_equal(a.z_pos, tokens.z_pos[a.latent_index])

    def coverage(sel):  # largest distance of any point to its nearest token
        return np.linalg.norm(pts[:, None] - pts[sel][None], axis=-1).min(1).max()

    uniform = np.random.default_rng(0).choice(len(pts), 100, replace=False)
    assert coverage(a.surface_index) < 0.8 * coverage(uniform)  # still spread like FPS, not a uniform draw
    for bad in (0, 2.5, True):
        with pytest.raises(ModelError, match="pool_factor must be an integer >= 1"):
            random_token_selection(tokens, 100, 16, rng, pool_factor=bad)


def test_object_tokens_validation():
    with pytest.raises(ModelError, match="f0 has 3 rows but f0_pos has 2"):
        ObjectTokens(np.zeros((3, 8)), np.zeros((2, 3)), np.zeros((1, 4)), np.zeros((1, 3)))
    with pytest.raises(ModelError, match="non-finite"):
        ObjectTokens(np.full((2, 8), np.nan), np.zeros((2, 3)), np.zeros((1, 4)), np.zeros((1, 3)))
    with pytest.raises(ModelError, match="z_pos: expected shape"):
        ObjectTokens(np.zeros((2, 8)), np.zeros((2, 3)), np.zeros((1, 4)), np.zeros((1, 2)))
