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


def _diagonal_object():
    """A base box, a drawer sliding along a diagonal, a door on a tilted hinge and a flap nested
    on the door, FIEs on the base and on the drawer: every case the axis-aligned procedural
    objects leave out."""
    import trimesh

    from funart.scene import ArticulatedObject, FunctionalElement, Joint, Part

    box = lambda c, e: trimesh.creation.box(extents=e).apply_translation(c)  # noqa: E731
    a = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    h = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    T = np.eye(4)
    T[:3, 3] = (0.1, -0.2, 0.3)
    return ArticulatedObject(
        "diag", "cabinet", base_mesh=box((0, 0, 0.5), (1, 0.6, 1)),
        parts=[
            Part("drawer0", "drawer", Joint("prismatic", tuple(a), (0.2, -0.3, 0.4), -0.05, 0.3), mesh=box((0.2, -0.3, 0.4), (0.3, 0.1, 0.1)),
                 fies=[FunctionalElement("handle0", "handle", face_indices=np.array([0, 1]), T_obj_fie=T)], free_range=(0.0, 0.2)),
            Part("door0", "door", Joint("revolute", tuple(h), (0.5, -0.3, 0.5), 0.0, 1.5), mesh=box((0.3, -0.32, 0.5), (0.4, 0.02, 0.8))),
            Part("flap0", "lid", Joint("revolute", (1.0, 0.0, 0.0), (0.3, -0.34, 0.85), -0.5, 0.0, parent="door0"), mesh=box((0.3, -0.34, 0.8), (0.3, 0.02, 0.1))),
        ],
        base_fies=[FunctionalElement("knob0", "knob", face_indices=np.array([2]), T_obj_fie=T)],
        source={"dataset": "handmade"},
    )


def test_diagonal_axes_nested_parts_and_base_fies():
    obj = _diagonal_object()
    before = obj.mesh_at().vertices.copy()
    f = np.array([1.3, 0.8, 1.1])
    big = scale_object(obj, f, name="diag_big")
    np.testing.assert_array_equal(obj.mesh_at().vertices, before)  # the input is left alone
    np.testing.assert_allclose(big.mesh_at().vertices, before * f, atol=1e-12)
    assert big.name == "diag_big" and obj.source == {"dataset": "handmade"}
    drawer, door, flap = big.parts
    a = obj.parts[0].joint.axis_array
    stretch = np.linalg.norm(f * a)
    assert not np.isclose(stretch, f).any()  # a diagonal axis: its travel is stretched by none of the factors
    assert drawer.joint.axis_array @ (f * a) > 0 and door.joint.axis_array @ (f * obj.parts[1].joint.axis_array) > 0
    assert (drawer.joint.lower, drawer.joint.upper) == pytest.approx((-0.05 * stretch, 0.3 * stretch))
    assert drawer.free_range == pytest.approx((0.0, 0.2 * stretch))
    # prismatic motion is exact: the stretched object's drawer at q * |S a| is the stretched drawer at q
    np.testing.assert_allclose(big.mesh_at({"drawer0": 0.2 * stretch}).vertices, obj.mesh_at({"drawer0": 0.2}).vertices * f, atol=1e-12)
    assert flap.joint.parent == "door0" and (door.joint.lower, door.joint.upper) == (0.0, 1.5)
    np.testing.assert_allclose(flap.joint.origin_array, f * obj.parts[2].joint.origin_array)
    for fie in (drawer.fies[0], big.base_fies[0]):
        np.testing.assert_allclose(fie.T_obj_fie[:3, 3], f * np.array([0.1, -0.2, 0.3]))
        np.testing.assert_allclose(fie.T_obj_fie[:3, :3], np.eye(3))
    big.mesh_at({"door0": 1.0, "flap0": -0.3})  # a valid object in every pose


def test_bad_factors_and_draws():
    obj = generate_object("drawer_chest", 0, name="d")
    for bad in ([1.0, 1.0], [1.0, 0.0, 1.0], [1.0, np.nan, 1.0], [1.0, np.inf, 1.0]):  # negative factors mirror (test below)
        with pytest.raises(InputError, match="factors"):
            scale_object(obj, bad)
    rng = np.random.default_rng(0)
    draws = np.array([random_scale_factors(rng, 1.3) for _ in range(200)])
    assert draws.min() >= 1 / 1.3 - 1e-12 and draws.max() <= 1.3 + 1e-12 and draws.std() > 0.05
    assert random_scale_factors(np.random.default_rng(5)) == random_scale_factors(np.random.default_rng(5))
    with pytest.raises(InputError, match="max_stretch"):
        random_scale_factors(rng, 0.5)


def test_a_mirrored_copy_turns_its_hinges_the_other_way():
    """x -> -x: the mirrored object at any joint value is the mirror image of the original at the
    same value (revolute axes negated, limits kept), with outward-facing triangles."""
    obj = _diagonal_object()
    f = np.array([-1.2, 0.9, 1.0])
    mir = scale_object(obj, f)
    for p, q in zip(obj.parts, mir.parts):
        value = 0.8 * q.joint.upper + 0.2 * q.joint.lower
        assert (q.joint.lower, q.joint.upper) == pytest.approx((p.joint.lower * (np.linalg.norm(f * p.joint.axis_array) if p.joint.type == "prismatic" else 1),
                                                                  p.joint.upper * (np.linalg.norm(f * p.joint.axis_array) if p.joint.type == "prismatic" else 1)))
        if p.joint.parent is None:
            np.testing.assert_allclose(mir.mesh_at({q.name: value}).vertices, obj.mesh_at({p.name: value if p.joint.type != "prismatic" else value / np.linalg.norm(f * p.joint.axis_array)}).vertices * f, atol=1e-9)
    assert mir.mesh_at().volume > 0  # winding restored: not an inside-out mesh
    T = mir.base_fies[0].T_obj_fie
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    with pytest.raises(InputError, match="non-zero"):
        scale_object(obj, (0.0, 1.0, 1.0))
