"""Procedural objects (funart.procgen) through CoACD, all exporters, validators and agreement."""

from __future__ import annotations

import numpy as np
import pytest

from funart.export.bundle import export_scene
from funart.export.collision import FAST_CONFIG, decompose_scene
from funart.export.fixtures import tilted_flap
from funart.export.mjcf import build_mjspec
from funart.geometry import make_transform
from funart.scene import Room, SceneGraph

from .conftest import hull_collision

procgen = pytest.importorskip("funart.procgen")


@pytest.mark.parametrize("category", ["light_switch", "microwave"])
def test_procedural_object_exports_valid_and_agreeing(category, coacd_cache, tmp_path):
    obj = procgen.generate_object(category, 0)
    obj.T_world_obj = make_transform(translation=(1.0, 1.0, 0.0))
    scene = SceneGraph(f"pg_{category}", [obj], room=Room(2.5, 2.5))
    collision = decompose_scene(scene, FAST_CONFIG, cache_dir=coacd_cache, progress=False)
    report = export_scene(scene, collision, tmp_path / "out")
    issues = {f: [(i.check, i.where, i.message) for i in v.issues if i.severity == "error"] for f, v in report.validation.items()}
    assert report.ok, (issues, [str(d) for d in report.agreement.disagreements])
    moving = {f"{obj.name}__{p.name}" for p in obj.movable_parts} | {f"{obj.name}__{f.name}" for _, f in obj.jointed_fies}
    assert set(report.agreement.records["usd"]) == set(report.agreement.records["urdf"]) == moving  # knobs, buttons, rockers too


def test_room_with_an_origin_offset(tmp_path):
    room = Room(2.0, 3.0, origin_m=(5.0, -1.0, 0.0), has_ceiling=False)
    obj = tilted_flap(T_world_obj=make_transform(translation=(6.0, 0.5, 0.0)))
    scene = SceneGraph("offset", [obj], room=room)
    model = build_mjspec(scene, hull_collision(scene)).compile()
    floor = model.geom("room__floor").id
    np.testing.assert_allclose(model.geom_pos[floor][:2], [6.0, 0.5])
    assert "room__ceiling" not in {model.geom(i).name for i in range(model.ngeom)}


@pytest.mark.parametrize("category", procgen.CATEGORIES)
def test_every_category_exports_in_all_formats_and_validates(category, tmp_path):
    """Exporters + validators + cross-format agreement on every category (component hulls
    instead of CoACD keep this fast; the CoACD path is covered above and by sim_check)."""
    obj = procgen.generate_object(category, 0)
    obj.T_world_obj = make_transform(translation=(1.5, 1.5, 0.0))
    scene = SceneGraph(f"pg_{category}", [obj], room=Room(3.0, 3.0))
    report = export_scene(scene, hull_collision(scene), tmp_path / "out")
    issues = {f: [(i.check, i.where, i.message) for i in v.issues if i.severity == "error"] for f, v in report.validation.items()}
    assert report.ok, (issues, [str(d) for d in report.agreement.disagreements])
