"""Every category: valid, closed meshes, exact FIE regions, free motion, wrong joints collide."""

from __future__ import annotations

import math

import numpy as np
import pytest

from funart.errors import ConfigError
from funart.procgen import CATEGORIES, generate_object
from funart.procgen.collision import Sweeper, object_obstacles
from funart.scene import FIE_LABELS, PART_LABELS, Joint, load_scene, save_scene, single_object_scene
from funart.scene.bodies import fie_bodies_as_parts

from .checks import (
    WRONG_MUST_COLLIDE,
    assert_closed_mesh,
    assert_fie_faces,
    assert_no_rest_overlap,
    free_to,
    opposite_edge_origin,
)

SEEDS = (0, 1, 2)
_CACHE: dict = {}


def obj_of(category, seed):
    key = (category, seed)
    if key not in _CACHE:
        _CACHE[key] = generate_object(category, seed)
    return _CACHE[key]


@pytest.fixture(params=[(c, s) for c in CATEGORIES for s in SEEDS], ids=lambda cs: f"{cs[0]}-{cs[1]}")
def obj(request):
    return obj_of(*request.param)


def test_unknown_category_lists_available():
    with pytest.raises(ConfigError, match="base_cabinet"):
        generate_object("spaceship", 0)


def test_structure_and_labels(obj):
    assert obj.category in CATEGORIES
    assert obj.source["generator"] == "funart.procgen" and obj.source["category"] == obj.category
    assert obj.movable_parts or obj.jointed_fies, "every category has a movable part or a jointed FIE"
    for p in obj.parts:
        assert p.label in PART_LABELS and p.label not in ("knob", "button", "switch"), f"{p.name}: an FIE made a part"
        assert abs(np.linalg.norm(p.joint.axis_array) - 1) < 1e-9
        if p.joint.limits is not None:
            lo, hi = p.joint.limits
            assert lo <= 0 <= hi and hi - lo > 0
            assert lo == 0 or hi == 0, f"{p.name}: range must hold only the opening side, got {p.joint.limits}"
        for f in p.fies:
            assert f.label in FIE_LABELS
    for owner, f in obj.jointed_fies:
        assert f.label in ("knob", "button", "switch") and f.joint.parent == (owner.name if owner else "base")
    lo, hi = obj.bounds()
    assert abs(lo[2]) < 1e-9, "object bottom at z = 0"
    blo, bhi = fie_bodies_as_parts(obj).base_mesh.bounds  # the base body without its knobs / buttons
    assert np.all(np.abs((blo + bhi)[:2] / 2) < 1e-6), f"base footprint not centred on the origin: {blo}, {bhi}"
    assert 0.02 < (hi - lo).max() < 2.5, f"implausible size {hi - lo}"


def test_round_trip(obj, tmp_path):
    save_scene(single_object_scene(obj), tmp_path / "o")
    back = load_scene(tmp_path / "o").objects[0]
    assert back.category == obj.category and back.source == obj.source
    np.testing.assert_allclose(back.base_mesh.vertices, obj.base_mesh.vertices)
    for p, q in zip(obj.parts, back.parts):
        assert p.joint == q.joint and p.label == q.label and p.name == q.name
        np.testing.assert_array_equal(p.mesh.faces, q.mesh.faces)
        for f, g in zip(p.fies, q.fies):
            np.testing.assert_array_equal(f.face_indices, g.face_indices)
            np.testing.assert_allclose(f.T_obj_fie, g.T_obj_fie, atol=1e-9)


def test_meshes_closed(obj):
    """Every rigid body and every jointed FIE's body is one closed solid."""
    split = fie_bodies_as_parts(obj)
    assert_closed_mesh(split.base_mesh, f"{obj.category}.base")
    for p in split.parts:
        assert_closed_mesh(p.mesh, f"{obj.category}.{p.name}")


def test_fie_regions(obj):
    assert_fie_faces(obj)


def test_no_overlap_at_rest(obj):
    assert_no_rest_overlap(obj)


def _moving(obj):
    """The object with jointed FIEs as bodies, and the names of everything that moves."""
    split = fie_bodies_as_parts(obj)
    return split, [p for p in split.parts if p.kind != "fixed" and not p.is_void]


def test_parts_move_freely_over_their_range(obj):
    obj, moving = _moving(obj)
    for p in moving:
        T = np.eye(4)
        sweeper = Sweeper(obj, p.name, object_obstacles(obj, p.name, T), T)
        if p.joint.type == "continuous":
            assert sweeper.free_to(2 * math.pi) == pytest.approx(2 * math.pi), f"{p.name} cannot spin"
            continue
        assert sweeper.free_range() == pytest.approx(p.joint.limits, abs=1e-9), (
            f"{obj.category}.{p.name} hits {sweeper.contacts(sweeper.free_to(p.joint.upper) + 1e-3)} "
            f"inside its range {p.joint.limits}"
        )


def test_wrong_joints_collide(obj):
    obj, moving = _moving(obj)
    for p in moving:
        if p.label not in WRONG_MUST_COLLIDE:
            continue
        j = p.joint
        span = j.upper if j.upper > 0 else j.lower
        flipped = free_to(obj, p.name, -span)
        assert abs(flipped) < 0.9 * abs(span), f"{obj.category}.{p.name}: the flipped direction does not collide"
        if j.type == "revolute" and p.label != "switch":
            moved = Joint(j.type, j.axis, tuple(opposite_edge_origin(p)), j.lower, j.upper, j.parent)
            assert abs(free_to(obj, p.name, span, moved)) < 0.9 * abs(span), (
                f"{obj.category}.{p.name}: a hinge on the opposite edge does not collide"
            )


@pytest.mark.parametrize("category", CATEGORIES)
def test_deterministic(category):
    a, b = generate_object(category, 7), generate_object(category, 7)
    c = generate_object(category, 8)
    assert a.base_mesh.vertices.tobytes() == b.base_mesh.vertices.tobytes()
    assert a.base_mesh.faces.tobytes() == b.base_mesh.faces.tobytes()
    assert [p.joint for p in a.parts] == [p.joint for p in b.parts]
    for p, q in zip(a.parts, b.parts):
        assert p.mesh.vertices.tobytes() == q.mesh.vertices.tobytes()
        assert p.mesh.faces.tobytes() == q.mesh.faces.tobytes()
    assert a.source == b.source and a.source != c.source
    assert a.base_mesh.vertices.shape != c.base_mesh.vertices.shape or not np.array_equal(a.base_mesh.vertices, c.base_mesh.vertices)


def test_generator_seed_is_recorded():
    rng = np.random.default_rng(3)
    obj = generate_object("base_cabinet", rng, name="cab")
    again = generate_object("base_cabinet", obj.source["seed"], name="cab")
    assert obj.name == "cab" and again.base_mesh.vertices.tobytes() == obj.base_mesh.vertices.tobytes()
