"""scale_object: the scaled GT object is the scaled geometry with joints, FIEs and ranges carried over."""

from __future__ import annotations

import numpy as np
import pytest

from funart.errors import InputError
from funart.procgen import generate_object
from funart.train.augment import random_scale_factors, scale_object


@pytest.mark.parametrize("category", ["drawer_chest", "wardrobe"])
def test_scaled_object_is_the_scaled_rest_mesh_with_kinematics_mapped(category):
    obj = generate_object(category, 3, name=category)
    f = np.array([1.25, 0.8, 1.1])
    big = scale_object(obj, f)
    np.testing.assert_allclose(big.mesh_at().vertices, obj.mesh_at().vertices * f, atol=1e-9)
    assert big.source["augment_scale"] == pytest.approx(list(f))
    for p, q in zip(obj.parts, big.parts):
        a, b = p.joint, q.joint
        assert np.linalg.norm(b.axis_array) == pytest.approx(1.0)
        # the image of the axis line is the new axis line
        for t in (-0.3, 0.7):
            pt = f * (a.origin_array + t * a.axis_array)
            d = pt - b.origin_array
            assert np.linalg.norm(d - d @ b.axis_array * b.axis_array) < 1e-9
        if a.type == "prismatic":
            stretch = np.linalg.norm(f * a.axis_array)
            assert (b.lower, b.upper) == pytest.approx((a.lower * stretch, a.upper * stretch))
            # a translated drawer of the scaled object is the scaled, translated drawer
            moved = big.mesh_at({q.name: b.upper}).vertices
            np.testing.assert_allclose(moved, obj.mesh_at({p.name: a.upper}).vertices * f, atol=1e-9)
        else:
            assert (b.lower, b.upper) == (a.lower, a.upper)
        for x, y in zip(p.fies, q.fies):
            np.testing.assert_array_equal(x.face_indices, y.face_indices)
            if x.T_obj_fie is not None:
                np.testing.assert_allclose(y.T_obj_fie[:3, 3], f * x.T_obj_fie[:3, 3])
    assert len(big.all_fies) == len(obj.all_fies) and (category != "drawer_chest" or big.all_fies)


def test_bad_factors_and_draws():
    obj = generate_object("drawer_chest", 0, name="d")
    for bad in ([1.0, 1.0], [1.0, 0.0, 1.0], [1.0, np.nan, 1.0], [-1.0, 1.0, 1.0]):
        with pytest.raises(InputError, match="factors"):
            scale_object(obj, bad)
    rng = np.random.default_rng(0)
    draws = np.array([random_scale_factors(rng, 1.3) for _ in range(200)])
    assert draws.min() >= 1 / 1.3 - 1e-12 and draws.max() <= 1.3 + 1e-12 and draws.std() > 0.05
    assert random_scale_factors(np.random.default_rng(5)) == random_scale_factors(np.random.default_rng(5))
    with pytest.raises(InputError, match="max_stretch"):
        random_scale_factors(rng, 0.5)
