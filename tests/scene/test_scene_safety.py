"""Scene files name only files inside their folder, and a revolute range is at most one turn."""

from __future__ import annotations

import json

import pytest
import trimesh

from funart.errors import SceneFormatError
from funart.procgen import generate_object
from funart.scene import Room, SceneGraph, load_scene, save_scene


@pytest.fixture()
def scene_dir(tmp_path):
    save_scene(SceneGraph("s", [generate_object("base_cabinet", 0, name="cab")], room=Room(2.5, 2.5)), tmp_path / "scene")
    return tmp_path / "scene"


def _edit(scene_dir, fn) -> None:
    path = scene_dir / "scene_graph.json"
    data = json.loads(path.read_text())
    fn(data["objects"][0])
    path.write_text(json.dumps(data))


@pytest.mark.parametrize("where", ["../outside.ply", "ABSOLUTE", "link/outside.ply"])
def test_a_mesh_outside_the_scene_folder_is_refused(scene_dir, tmp_path, where):
    trimesh.creation.box().export(tmp_path / "outside.ply")  # a readable mesh: only its place is wrong
    (scene_dir / "link").symlink_to(tmp_path)
    rel = str(tmp_path / "outside.ply") if where == "ABSOLUTE" else where
    _edit(scene_dir, lambda o: o.__setitem__("base_mesh", rel))
    with pytest.raises(SceneFormatError, match="is outside the scene folder"):
        load_scene(scene_dir)


def test_etc_hostname_is_never_opened(scene_dir):
    _edit(scene_dir, lambda o: o.__setitem__("base_mesh", "../../../../../../../../etc/hostname"))
    with pytest.raises(SceneFormatError, match="outside the scene folder"):
        load_scene(scene_dir)


def test_a_revolute_range_of_20_rad_is_refused(scene_dir):
    def widen(obj):
        part = next(p for p in obj["parts"] if p["joint"]["type"] == "revolute")
        part["joint"]["lower"], part["joint"]["upper"] = 0.0, 20.0

    if not any(p.joint.type == "revolute" for p in load_scene(scene_dir).objects[0].parts):
        pytest.skip("the generated cabinet has no hinged part")
    _edit(scene_dir, widen)
    with pytest.raises(SceneFormatError, match="more than a full turn"):
        load_scene(scene_dir)
