"""export_scene (all formats, one atomic folder, report) and the ``funart export`` command."""

from __future__ import annotations

import json

import pytest
import trimesh

from funart.cli import main
from funart.errors import ExportError
from funart.export import FORMATS, get_format
from funart.export.bundle import REPORT_FILE, export_scene
from funart.export.collision import CollisionResult, SceneCollision
from funart.scene import save_scene
from funart.manifest import MANIFEST_NAME


def test_export_scene_writes_all_formats_and_a_report(room_scene, room_collision, tmp_path):
    report = export_scene(room_scene, room_collision, tmp_path / "out")
    assert report.ok
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [REPORT_FILE, MANIFEST_NAME, "mjcf", "urdf", "usd"]
    data = json.loads((tmp_path / "out" / REPORT_FILE).read_text())
    assert data["ok"] and data["schema"] == "funart.export_report"
    assert data["formats"]["usd"]["main"] == "usd/scene.usda"
    assert data["formats"]["urdf"]["validation"]["path"] == "urdf/scene.urdf"  # relative, not the temp dir
    assert str(tmp_path) not in (tmp_path / "out" / REPORT_FILE).read_text()
    assert data["agreement"]["ok"] and set(data["agreement"]["joints"]) == {"scene", "urdf", "mjcf", "usd"}
    assert data["collision"]["cab/door"]["hulls"] == len(room_collision.hulls("cab", "door"))


def test_a_failing_format_leaves_no_output(room_scene, room_collision, tmp_path):
    planar = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]], [[0, 1, 2], [1, 3, 2], [0, 2, 1], [1, 2, 3]], process=False)
    bad = SceneCollision(dict(room_collision.results))
    bad.results[("cab", "drawer")] = CollisionResult([planar], "coacd")
    with pytest.raises(ExportError):
        export_scene(room_scene, bad, tmp_path / "out", formats=("urdf", "mjcf", "usd"))  # urdf is written, mjcf fails
    assert list(tmp_path.iterdir()) == []


def test_a_body_without_collision_makes_the_export_not_ok(room_scene, room_collision, tmp_path):
    bare = SceneCollision(dict(room_collision.results))
    bare.results[("cab", "drawer")] = CollisionResult([], "none", ["no usable collision hull"])
    report = export_scene(room_scene, bare, tmp_path / "out")
    assert not report.ok and report.collision_missing == ["cab/drawer"]
    data = json.loads((tmp_path / "out" / REPORT_FILE).read_text())
    assert data["ok"] is False and data["collision_missing"] == ["cab/drawer"]
    assert data["collision"]["cab/drawer"]["method"] == "none" and data["collision"]["cab/drawer"]["hulls"] == 0
    assert {f for f, v in data["formats"].items() if any(i["check"] == "collision" for i in v["validation"]["issues"])} == {"urdf", "mjcf", "usd"}


def test_cli_export_says_which_body_has_no_collision(tmp_path, capsys):
    from funart.scene import Joint, Part, single_object_scene
    from funart.scene.objects import ArticulatedObject
    from funart.export.fixtures import box

    ghost = Part("lid", "lid", Joint("revolute", axis=(1, 0, 0), origin=(0, 0.1, 0.2), lower=0, upper=1.5))  # no mesh, no mask
    save_scene(single_object_scene(ArticulatedObject("bin", "box", base_mesh=box((-0.1, -0.1, 0), (0.1, 0.1, 0.2)), parts=[ghost])), tmp_path / "scene")
    rc = main(["export", str(tmp_path / "scene"), "--out", str(tmp_path / "out"), "--no-cache", "--formats", "mjcf"])
    assert rc == 1
    assert "NO collision geometry for bin/lid" in capsys.readouterr().err
    assert json.loads((tmp_path / "out" / REPORT_FILE).read_text())["collision_missing"] == ["bin/lid"]


def test_registry():
    assert set(FORMATS) == {"urdf", "mjcf", "usd"}
    assert get_format("usd").write.__name__ == "write_usd"
    with pytest.raises(ExportError, match="Available formats"):
        get_format("sdf")


def test_cli_export(room_scene, coacd_cache, tmp_path, capsys):
    save_scene(room_scene, tmp_path / "scene")
    out = tmp_path / "export"
    rc = main(["export", str(tmp_path / "scene"), "--out", str(out), "--fast", "--cache", str(coacd_cache), "--formats", "mjcf,usd"])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == [REPORT_FILE, MANIFEST_NAME, "mjcf", "usd"]
    assert "agreement: ok" in capsys.readouterr().err
    data = json.loads((out / REPORT_FILE).read_text())
    assert data["ok"] and set(data["formats"]) == {"mjcf", "usd"}


def test_cli_errors(tmp_path, capsys):
    assert main(["export", str(tmp_path), "--out", str(tmp_path / "o")]) == 2  # no scene_graph.json
    assert "error" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["export", str(tmp_path), "--out", str(tmp_path / "o"), "--formats", "sdf"])


def test_exports_are_deterministic(room_scene, room_collision, tmp_path):
    first = export_scene(room_scene, room_collision, tmp_path / "a", validate=False, agreement=False)
    export_scene(room_scene, room_collision, tmp_path / "b", validate=False, agreement=False)
    for files in first.files.values():
        for rel in files:
            assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel


def test_report_survives_non_finite_values():
    from funart.export.bundle import _finite

    assert _finite({"range": (0.0, float("nan")), "x": [float("inf")]}) == {"range": [0.0, "nan"], "x": ["inf"]}


def test_export_progress_steps_through_writes_validations_and_agreement(room_scene, room_collision, tmp_path, terminal):
    export_scene(room_scene, room_collision, tmp_path / "quiet")
    assert terminal.text() == ""
    export_scene(room_scene, room_collision, tmp_path / "shown", progress=True)
    drawn = terminal.text()
    assert "export" in drawn and "7/7" in drawn and "agreement checked" in drawn  # the last state is always drawn
