"""Scene composer: placement rules, no overlaps at rest, exact and tight free ranges."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from funart.errors import ConfigError
from funart.procgen import generate_object, generate_scene
from funart.procgen.collision import Sweeper, body_name, descendants
from funart.procgen.composer import compute_free_ranges, unexpected_rest_contacts, wall_transform, world_aabb, world_manager
from funart.scene import Room, SceneGraph, load_scene, save_scene

_SCENES: dict = {}


def scene_of(seed, **kw):
    key = (seed, tuple(sorted(kw.items())))
    if key not in _SCENES:
        _SCENES[key] = generate_scene(seed, **kw)
    return _SCENES[key]


@pytest.fixture(params=[0, 1], ids=lambda s: f"scene{s}")
def scene(request):
    return scene_of(request.param, n_objects=6)


def test_objects_inside_room_and_apart(scene):
    room = scene.room
    hi = np.array([room.size_x_m, room.size_y_m, room.height_m])
    assert len(scene.objects) + len(scene.source["skipped"]) == 6
    for obj in scene.objects:
        box = world_aabb(obj.T_world_obj, obj.bounds())
        assert np.all(box[0] >= -1e-9) and np.all(box[1] <= hi + 1e-9), f"{obj.name} leaves the room: {box}"
    assert not unexpected_rest_contacts(scene), "objects touch each other or the walls at rest"


def test_mounting_rules(scene):
    for p in scene.source["placements"]:
        obj = scene.object(p["object"])
        z = world_aabb(obj.T_world_obj, obj.bounds())[0][2]
        if p["category"] == "wall_cabinet":
            assert z > 1.2
        elif p["category"] in ("window_hinged", "window_sliding"):
            assert z >= 0.3
        elif p["category"] == "light_switch":
            assert 0.9 < z < 1.25
        elif p["mount"] == "floor":
            assert abs(z) < 1e-9
        # the object's back is against its wall and its front faces into the room
        front = obj.T_world_obj[:3, :3] @ np.array([0.0, -1.0, 0.0])
        inward = {"north": (0, -1, 0), "south": (0, 1, 0), "west": (1, 0, 0), "east": (-1, 0, 0)}[p["wall"]]
        np.testing.assert_allclose(front, inward, atol=1e-9)


def test_free_ranges_inside_nominal_and_tight(scene):
    manager = world_manager(scene)
    for obj in scene.objects:
        for part in obj.parts:
            if part.joint.limits is None:
                assert part.free_range is None
                continue
            lo, hi = part.free_range
            nlo, nhi = part.joint.limits
            assert nlo <= lo <= 0.0 <= hi <= nhi
            moving = descendants(obj, part.name)
            for n in moving:
                manager.remove_object(body_name(obj, n))
            sweeper = Sweeper(obj, part.name, manager, obj.T_world_obj)
            assert sweeper.is_free(hi), f"{obj.name}.{part.name} collides at its free limit {hi}"
            if hi < nhi:  # truncated: just past the limit it must touch something
                eps = 0.002 / (sweeper.reach if part.joint.type == "revolute" else 1.0)
                assert not sweeper.is_free(min(nhi, hi + eps)), f"{obj.name}.{part.name}: free range not tight"
            for n in moving:
                manager.add_object(body_name(obj, n), obj.part(n).mesh, transform=obj.T_world_obj)


def test_round_trip_and_determinism(scene, tmp_path):
    save_scene(scene, tmp_path / "s")
    back = load_scene(tmp_path / "s")
    assert back.room == scene.room and back.source == scene.source
    for a, b in zip(scene.objects, back.objects):
        np.testing.assert_allclose(a.T_world_obj, b.T_world_obj, atol=1e-12)
        assert [p.free_range for p in a.parts] == [p.free_range for p in b.parts]
    seed = scene.source["seed"]
    again = generate_scene(seed, n_objects=6)
    assert again.source == scene.source
    assert [p.free_range for o in again.objects for p in o.parts] == [p.free_range for o in scene.objects for p in o.parts]


def test_arguments():
    sc = scene_of(5, n_objects=3, categories=("base_cabinet", "light_switch"), room_size_m=(3.0, 2.5))
    assert {o.category for o in sc.objects} <= {"base_cabinet", "light_switch"}
    assert (sc.room.size_x_m, sc.room.size_y_m) == (3.0, 2.5)
    with pytest.raises(ConfigError, match="Available categories"):
        generate_scene(0, categories=["teleporter"])


def _first(category, cond):
    """The first seed (deterministic scan) whose object satisfies ``cond``."""
    for seed in range(200):
        obj = generate_object(category, seed)
        if cond(obj):
            return obj
    raise AssertionError(f"no {category} seed satisfies the condition")


def _solo(obj, room, wall, u, z=0.0):
    T = wall_transform(room, obj.bounds(), wall, u, z, 0.002)
    return dataclasses.replace(obj, T_world_obj=T)


def test_walls_truncate_lid_and_door():
    """A chest lid leaning back meets the wall behind it; a room door hinged next to a corner
    meets the side wall soon after 90 degrees."""
    room = Room(3.0, 3.0, 2.6)
    chest = _first("storage_box", lambda o: o.part("lid0").joint.upper > math.radians(100))
    door = _first("room_door", lambda o: o.part("door0").extras["hinge"] == "left" and o.part("door0").joint.upper > math.radians(105))
    w = door.bounds()[1][0] - door.bounds()[0][0]
    scene = SceneGraph("trunc", [_solo(chest, room, "south", 1.5), _solo(dataclasses.replace(door, name="door"), room, "north", w / 2 + 0.003)],
                       room=room)
    records = compute_free_ranges(scene)
    by_part = {(r["object"], r["part"]): r for r in records}
    lid = by_part[("storage_box", "lid0")]
    assert lid["free"][1] < lid["nominal"][1] - 0.05 and "room/wall_south" in lid["blocked_by"]
    assert math.radians(85) < lid["free"][1] < math.radians(100)  # leans back until it meets the wall
    d = by_part[("door", "door0")]
    assert "room/wall_west" in d["blocked_by"] and math.radians(90) < d["free"][1] < math.radians(100)
    assert scene.object("storage_box").part("lid0").free_range == pytest.approx(tuple(lid["free"]))


def test_side_wall_truncates_cabinet_door():
    room = Room(3.0, 3.0, 2.6)
    cab = _first("base_cabinet", lambda o: any(
        p.label == "door" and p.extras["hinge"] == "left" and p.joint.upper > math.radians(100)
        and p.mesh.bounds[0][0] < o.base_mesh.bounds[0][0] + 0.03 for p in o.parts))
    w = cab.bounds()[1][0] - cab.bounds()[0][0]
    scene = SceneGraph("corner", [_solo(cab, room, "north", w / 2 + 0.004)], room=room)
    records = compute_free_ranges(scene)
    left = [p for p in scene.objects[0].parts if p.label == "door" and p.extras["hinge"] == "left"
            and p.mesh.bounds[0][0] < cab.base_mesh.bounds[0][0] + 0.03][0]
    assert left.free_range[1] < left.joint.upper - 0.05
    assert any(r["part"] == left.name and "room/wall_west" in r["blocked_by"] for r in records)
    # a drawer or a door away from the wall keeps its full range
    others = [p for p in scene.objects[0].parts if p.joint.limits and p.mesh.bounds[0][0] > cab.base_mesh.bounds[0][0] + 0.1]
    assert all(p.free_range == pytest.approx(p.joint.limits) for p in others if p.label == "drawer")
