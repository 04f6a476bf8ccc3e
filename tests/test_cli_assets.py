"""``funart assets``: help, list, import, preview and generate, through ``funart.cli.main``."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image

from funart.cli import main
from funart.geometry import make_transform
from funart.scene import ArticulatedObject, FunctionalElement, Joint, Part, Room, SceneGraph, load_scene, save_scene, single_object_scene
from _helpers import box_between


def _cabinet(name: str = "cab") -> ArticulatedObject:
    door_mesh = trimesh.util.concatenate([box_between((-0.3, -0.22, 0.0), (0.3, -0.2, 0.8)), box_between((0.2, -0.26, 0.3), (0.24, -0.22, 0.5))])
    door = Part(
        "door0",
        "door",
        Joint("revolute", (0, 0, -1), (-0.3, -0.21, 0.4), 0.0, 1.5),
        mesh=door_mesh,
        fies=[FunctionalElement("door0_handle0", "handle", face_indices=np.arange(12, 24))],
    )
    return ArticulatedObject(name, "base_cabinet", base_mesh=box_between((-0.3, -0.2, 0.0), (0.3, 0.2, 0.8)), parts=[door])


def _png_size(path) -> tuple[int, int]:
    with Image.open(path) as im:
        assert im.mode == "RGB"
        return im.size


@pytest.mark.parametrize("argv", [["assets", "--help"], ["assets", "generate", "--help"], ["assets", "import", "--help"], ["assets", "preview", "--help"], ["assets", "list", "--help"]])
def test_every_subcommand_has_help(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    assert "usage: funart assets" in capsys.readouterr().out


def test_no_action_prints_help(capsys):
    assert main(["assets"]) == 1
    assert "generate" in capsys.readouterr().out


def test_list_prints_categories(capsys):
    assert main(["assets", "list"]) == 0
    out = capsys.readouterr().out
    assert "Refrigerator/MiniFridge: height 0.85 m" in out
    try:
        from funart.procgen import CATEGORIES
    except ImportError:
        return
    for name in CATEGORIES:
        assert f"  {name}\n" in out


def test_preview_object_and_scene(tmp_path, capsys):
    folder = tmp_path / "cab"
    save_scene(single_object_scene(_cabinet()), folder)
    assert main(["assets", "preview", str(folder), "--width", "120", "--height", "90"]) == 0
    assert _png_size(folder / "preview.png") == (3 * 120 + 8, 90 + 4)  # rest / half open / open
    out_png = tmp_path / "views.png"
    assert main(["assets", "preview", str(folder), "--out", str(out_png), "--views", "front", "top", "--width", "100", "--height", "80", "--no-axes"]) == 0
    assert _png_size(out_png) == (3 * 100 + 8, 2 * 80 + 6)
    a = _cabinet("cab_a")
    a.T_world_obj = make_transform(translation=(1.0, 2.5, 0.0))
    save_scene(SceneGraph("room0", [a], room=Room(3.0, 3.0)), tmp_path / "room0")
    assert main(["assets", "preview", str(tmp_path / "room0"), "--width", "120", "--height", "90"]) == 0
    assert _png_size(tmp_path / "room0" / "preview.png") == (2 * 120 + 6, 90 + 4)  # two scene views
    assert "wrote" in capsys.readouterr().out


def test_preview_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:  # argparse: the folder does not exist
        main(["assets", "preview", str(tmp_path / "missing")])
    assert exc.value.code == 2
    (tmp_path / "empty").mkdir()
    assert main(["assets", "preview", str(tmp_path / "empty")]) == 2
    assert "scene_graph.json" in capsys.readouterr().err


def test_import_errors(tmp_path, capsys):
    (tmp_path / "nothing").mkdir()
    assert main(["assets", "import", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert "neither an object folder" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_import_object_and_root(partnet_dir, tmp_path, capsys):
    out = tmp_path / "imported"
    assert main(["assets", "import", str(partnet_dir / "41004"), "--out", str(out)]) == 0
    scene = load_scene(out / "pm_41004")
    obj = scene.objects[0]
    assert obj.source["id"] == "41004" and obj.source["scale_m_per_unit"] > 0
    assert [p.label for p in obj.parts] == ["door"] and obj.parts[0].fies
    assert _png_size(out / "pm_41004" / "preview.png")[0] > 900
    assert main(["assets", "import", str(partnet_dir), "--ids", "7310", "12249", "--out", str(out), "--no-preview"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["import_report.json", "pm_12249", "pm_41004", "pm_7310"]
    assert not (out / "pm_7310" / "preview.png").exists()
    assert "imported 2 object(s)" in capsys.readouterr().out
    assert main(["assets", "import", str(partnet_dir / "41004"), "--ids", "1", "--out", str(out)]) == 2
    assert main(["assets", "import", str(partnet_dir), "--ids", "nope", "--out", str(out)]) == 2
    assert "no rows for ids" in capsys.readouterr().err


def test_generate_objects_is_deterministic(tmp_path):
    procgen = pytest.importorskip("funart.procgen")
    category = sorted(procgen.CATEGORIES)[0]
    assert main(["assets", "generate", "--category", category, "--count", "2", "--seed", "7", "--out", str(tmp_path / "a")]) == 0
    folders = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert folders == [f"{category}_00007", f"{category}_00008"]
    for name in folders:
        assert (tmp_path / "a" / name / "preview.png").is_file()
        assert load_scene(tmp_path / "a" / name).objects[0].category
    assert main(["assets", "generate", "--category", category, "--count", "1", "--seed", "7", "--out", str(tmp_path / "b"), "--no-preview"]) == 0
    first = f"{category}_00007"
    assert (tmp_path / "a" / first / "scene_graph.json").read_bytes() == (tmp_path / "b" / first / "scene_graph.json").read_bytes()


def test_generate_errors(tmp_path, capsys):
    procgen = pytest.importorskip("funart.procgen")
    assert main(["assets", "generate", "--category", "no_such_thing", "--out", str(tmp_path)]) == 2
    assert "unknown category" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # --category and --scenes are exclusive, one is required
        main(["assets", "generate", "--out", str(tmp_path)])
    assert exc.value.code == 2
    with pytest.raises(SystemExit):
        main(["assets", "generate", "--category", "x", "--count", "0", "--out", str(tmp_path)])
    if not hasattr(procgen, "generate_scene"):
        assert main(["assets", "generate", "--scenes", "1", "--out", str(tmp_path / "s")]) == 2


def test_generate_scenes(tmp_path):
    procgen = pytest.importorskip("funart.procgen")
    if not hasattr(procgen, "generate_scene"):
        pytest.skip("funart.procgen has no generate_scene yet")
    assert main(["assets", "generate", "--scenes", "1", "--seed", "3", "--out", str(tmp_path)]) == 0
    (folder,) = list(tmp_path.iterdir())
    scene = load_scene(folder)
    assert scene.objects and (folder / "preview.png").is_file()
