"""``funart check`` and ``funart plan`` on a tiny scene (convex bodies, so CoACD is quick)."""

from __future__ import annotations

import json

import pytest

from funart.cli import main
from funart.scene import ArticulatedObject, Joint, Part, Scores, SceneGraph, load_scene, save_scene

from helpers import box


def chest(lid_joint: Joint, scores=None) -> SceneGraph:
    base = box((-0.2, -0.15, 0.0), (0.2, 0.15, 0.3))
    lid = box((-0.2, -0.15, 0.302), (0.2, 0.15, 0.322))
    obj = ArticulatedObject("chest", "storage_box", base_mesh=base, parts=[Part("lid", "lid", lid_joint, mesh=lid, scores=scores)])
    return SceneGraph("tiny", [obj])


LID = Joint("revolute", axis=(-1.0, 0.0, 0.0), origin=(0.0, 0.15, 0.302), lower=0.0, upper=1.9)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("coacd")


def test_check_cli_writes_reports_scene_and_swept_volumes(tmp_path, cache, capsys):
    # predicted lid with the sign flipped (it would open into the box) and no room
    bad = Joint("revolute", axis=(1.0, 0.0, 0.0), origin=LID.origin, lower=0.0, upper=1.9)
    save_scene(chest(bad, Scores(predictor=0.8)), tmp_path / "scene")
    out = tmp_path / "out"
    rc = main(["check", str(tmp_path / "scene"), "--out", str(out), "--cache", str(cache), "--quiet", "--resolve-direction",
               "--clip-ranges", "--swept-volumes", "--plan", "chest/lid=1.0", "--fast-collision"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "1 joints swept" in printed and "plan chest/lid -> 1: free" in printed
    report = json.loads((out / "report.json").read_text())
    js = report["objects"][0]["joints"][0]
    assert js["notes"]["direction"]["flipped"] and js["free_fraction"] == 1.0
    scene = load_scene(out / "scene")
    lid = scene.object("chest").part("lid")
    assert lid.joint.axis == (-1.0, 0.0, 0.0) and lid.scores.simulation > 0.9 and lid.scores.fused is not None
    assert (out / "summary.md").is_file() and (out / "swept" / "chest__lid.stl").is_file()
    assert json.loads((out / "plans.json").read_text())[0]["free"]
    assert "direction resolved" in (out / "changes.txt").read_text()


def test_plan_cli_with_obstacle(tmp_path, cache, capsys):
    save_scene(chest(LID), tmp_path / "scene")
    # a box hanging 10 cm above the lid's front: the lid hits it
    rc = main(["plan", str(tmp_path / "scene"), "chest/lid=1.5", "--cache", str(cache), "--quiet", "--fast-collision",
               "--obstacle", "box:arm:0.1,0.05,0.05@0,-0.05,0.5", "--json", str(tmp_path / "plan.json")])
    assert rc == 1
    assert "BLOCKED" in capsys.readouterr().out
    r = json.loads((tmp_path / "plan.json").read_text())[0]
    assert r["first_block"]["partner"] == "obstacle__arm__0" and 0.2 < r["first_block"]["value"] < 1.5


def test_cli_errors_are_one_line(tmp_path, cache, capsys):
    save_scene(chest(LID), tmp_path / "scene")
    rc = main(["plan", str(tmp_path / "scene"), "chest/nope=1", "--cache", str(cache), "--quiet", "--fast-collision"])
    assert rc == 2 and "has no part nope; its parts: lid" in capsys.readouterr().err
    rc = main(["plan", str(tmp_path / "scene"), "chest/lid", "--cache", str(cache), "--quiet"])
    assert rc == 2 and "OBJECT/PART=VALUE" in capsys.readouterr().err


def test_plan_cli_on_exported_mjcf(tmp_path, cache, capsys):
    from funart.export.collision import FAST_CONFIG, decompose_scene
    from funart.export.mjcf import export_mjcf

    scene = chest(LID)
    xml = export_mjcf(scene, decompose_scene(scene, FAST_CONFIG, cache_dir=cache, progress=False), tmp_path / "mjcf")
    assert main(["plan", str(xml), "chest/lid=1.5", "--quiet"]) == 0
    assert main(["plan", str(xml), "chest/lid=1.5", "--quiet", "--obstacle", "box:arm:0.1,0.05,0.05@0,-0.05,0.5"]) == 1
    assert "BLOCKED" in capsys.readouterr().out
