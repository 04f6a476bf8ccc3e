"""funart.geometry: the canonicalization tau and its re-expression in another frame."""

from __future__ import annotations

import numpy as np
import pytest

from funart.geometry import Canonicalization, make_transform


def test_in_frame_takes_points_of_the_translated_frame():
    rng = np.random.default_rng(0)
    tau = Canonicalization(np.array([1.0, 2.0, 0.5]), 0.8)
    T = make_transform(translation=(0.9, 1.7, 0.1))
    x_obj = rng.normal(size=(20, 3))
    x_world = x_obj + T[:3, 3]
    local = tau.in_frame(T)
    np.testing.assert_allclose(local.forward(x_obj), tau.forward(x_world))
    np.testing.assert_allclose(local.inverse(tau.forward(x_world)), x_obj)
    assert local.scale == tau.scale


def test_in_frame_refuses_a_rotated_frame():
    T = make_transform(translation=(0.0, 0.0, 0.0))
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    with pytest.raises(ValueError, match="translation-only"):
        Canonicalization(np.zeros(3), 1.0).in_frame(T)
