"""Rest overlaps of authored parts are trimmed at export: no interpenetration at rest, little of
either body removed, nothing emptied; predicted parts and the cache key are left alone."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from funart.export.collision import CollisionConfig, decompose_scene
from funart.export.collision_trim import _Piece, best_cut, trim_order
from funart.export.fixtures import box
from funart.scene import Joint, Part, Scores, single_object_scene
from funart.scene.objects import ArticulatedObject

CARCASS = box((-0.3, -0.2, 0.0), (0.3, 0.2, 0.6))
# a door 2 cm thick whose back sinks 6 mm into the carcass front (y = -0.2) at rest
DOOR = box((-0.29, -0.22, 0.01), (0.29, -0.194, 0.59))
HINGE = Joint("revolute", axis=(0.0, 0.0, 1.0), origin=(-0.29, -0.22, 0.3), lower=0.0, upper=1.5)


def _object(door_mesh=DOOR, scores=None, joint=HINGE) -> ArticulatedObject:
    door = Part("door", "door", joint, mesh=door_mesh, scores=scores)
    return ArticulatedObject("o", "storage_furniture", base_mesh=CARCASS, parts=[door])


def _deepest_overlap(a: list[trimesh.Trimesh], b: list[trimesh.Trimesh]) -> float:
    """The largest separating translation over the face normals of every overlapping pair (m)."""
    worst = 0.0
    for ha in a:
        for hb in b:
            cut = best_cut(_Piece(ha), _Piece(hb), 0.0)
            if cut is not None:
                worst = max(worst, cut[2])
    return worst


def test_a_part_sunk_into_its_parent_is_trimmed_to_touch_it():
    obj = _object()
    raw = decompose_scene(single_object_scene(obj), CollisionConfig(trim_rest_overlaps=False), progress=False)
    trimmed = decompose_scene(single_object_scene(obj), CollisionConfig(), progress=False)
    assert _deepest_overlap(raw.hulls("o", "door"), raw.hulls("o", "base")) > 0.005
    assert _deepest_overlap(trimmed.hulls("o", "door"), trimmed.hulls("o", "base")) <= 1e-9
    # the carcass loses its front 6 mm (6 of 400 mm: a smaller share than the door's 6 of 26 mm)
    assert min(h.bounds[0][1] for h in trimmed.hulls("o", "base")) >= -0.194 - 1e-9
    before = sum(h.volume for r in raw.results.values() for h in r.hulls)
    after = sum(h.volume for r in trimmed.results.values() for h in r.hulls)
    assert 0.9 * before < after < before
    notes = [n for r in trimmed.results.values() for n in r.notes if n.startswith("rest overlap trimmed")]
    assert notes and "deepest 6.0 mm" in notes[0]
    # both bodies remember how deep the authored meshes overlapped (the sweep discounts it)
    assert trimmed.results[("o", "door")].rest_overlap_m == {"base": pytest.approx(0.006, abs=1e-9)}
    assert trimmed.results[("o", "base")].rest_overlap_m == {"door": pytest.approx(0.006, abs=1e-9)}
    assert raw.results[("o", "door")].rest_overlap_m == {}


def test_trimming_does_not_read_the_joint():
    """The same geometry gives the same hulls whatever the joint: a wrong joint still collides."""
    slide = Joint("prismatic", axis=(0.0, -1.0, 0.0), origin=(0.0, 0.0, 0.3), lower=0.0, upper=0.3)
    a = decompose_scene(single_object_scene(_object()), CollisionConfig(), progress=False)
    b = decompose_scene(single_object_scene(_object(joint=slide)), CollisionConfig(), progress=False)
    for key in a:
        assert [np.asarray(h.vertices).tolist() for h in a.results[key].hulls] == [np.asarray(h.vertices).tolist() for h in b.results[key].hulls]


def test_predicted_parts_keep_their_overlap():
    """A predicted part sunk into its parent is evidence (a duplicate, a mask over the carcass)."""
    obj = _object(scores=Scores(predictor=0.9))
    out = decompose_scene(single_object_scene(obj), CollisionConfig(), progress=False)
    assert _deepest_overlap(out.hulls("o", "door"), out.hulls("o", "base")) > 0.005
    assert not any("trimmed" in n for r in out.results.values() for n in r.notes)


def test_a_part_inside_its_parent_is_never_emptied():
    inner = box((-0.1, -0.1, 0.1), (0.1, 0.1, 0.3))  # wholly inside the solid carcass box
    out = decompose_scene(single_object_scene(_object(door_mesh=inner)), CollisionConfig(), progress=False)
    assert out.hulls("o", "door") and out.hulls("o", "base") and not out.missing()


def test_trim_settings_are_not_in_the_per_body_cache_key():
    fields = CollisionConfig(trim_rest_overlaps=False, rest_overlap_tol_m=0.004).cache_fields()
    assert fields == CollisionConfig().cache_fields()
    assert "trim_rest_overlaps" not in fields and "rest_overlap_tol_m" not in fields


def test_bodies_are_trimmed_parents_first():
    parts = [
        Part("knob", "knob", Joint("revolute", (0, 1, 0), (0, -0.23, 0.3), 0.0, 1.0, parent="door"), mesh=box((-0.01, -0.24, 0.29), (0.01, -0.22, 0.31))),
        Part("door", "door", HINGE, mesh=DOOR),
    ]
    assert trim_order(ArticulatedObject("o", "x", base_mesh=CARCASS, parts=parts)) == ["base", "door", "knob"]
