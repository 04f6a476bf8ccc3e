"""The same procedural cabinet exported with convex parts and with whole-mesh collision, read
back as a user's twin in URDF, MJCF and USD: the whole-mesh one is flagged, the convex one not."""

from __future__ import annotations

import json

import pytest

from twin_helpers import TWIN_FILES
from funart.cli import main
from funart.twins import load_twin
from funart.twins.check import check_twin, penetration_by_partner


@pytest.fixture(scope="module")
def checked(twin_pair):
    return {(kind, fmt): check_twin(load_twin(twin_pair[kind] / rel)) for kind in ("convex", "whole") for fmt, rel in TWIN_FILES.items()}


@pytest.mark.parametrize("fmt", list(TWIN_FILES))
def test_whole_mesh_collision_is_a_defect(checked, fmt):
    tr = checked[("whole", fmt)]
    assert tr.twin.format == fmt and not tr.ok
    [obj] = tr.twin.scene.objects
    assert obj.name == "ns" and [p.name for p in obj.parts] == ["drawer0"]
    # the carcass' hull swallows the drawer: named, with the measured penetration
    carcass = [d for d in tr.defects if d.body == "base"]
    assert len(carcass) == 1 and len(tr.defects) == 1
    d = carcass[0]
    assert d.link == "ns__base" and d.convexity.nonconvex and d.convexity.concavity_m > 0.05
    w = d.worst
    assert w.partner_link == "ns__drawer0" and w.state == "rest"
    assert w.hull_penetration_m > 0.1 and w.mesh_penetration_m < 0.5 * w.filled_overlap_m
    assert "ns__base" in d.message() and "swallows 'ns__drawer0'" in d.message() and "mm penetration at rest" in d.message()
    # the sweep reports the same penetration for the drawer's joint against the carcass
    pens = penetration_by_partner(tr)["ns/drawer0"]
    assert pens["ns__base"] == pytest.approx(w.hull_penetration_m, abs=1e-4)
    js = tr.report.joint("ns", "drawer0")
    assert "penetrating_at_rest" in js.flags
    # the drawer's own mesh is not convex either, but nothing sits in its cavity: a warning only
    codes = [(x.code, x.where) for x in tr.warnings]
    assert any(c == "nonconvex_collision" and "ns__drawer0" in where for c, where in codes)


@pytest.mark.parametrize("fmt", list(TWIN_FILES))
def test_convex_parts_are_not_flagged(checked, fmt):
    tr = checked[("convex", fmt)]
    assert tr.ok and tr.defects == []
    assert not [w for w in tr.warnings if w.code == "nonconvex_collision"]
    assert len(tr.twin.geometry) > 2  # the CoACD pieces, one geom each
    assert all(not c.nonconvex for c in tr.convexity.values())
    pens = penetration_by_partner(tr)["ns/drawer0"]
    assert max(pens.values(), default=0.0) < 0.002  # the convex drawer clears its carcass
    js = tr.report.joint("ns", "drawer0")
    assert "penetrating_at_rest" not in js.flags and js.free_fraction == 1.0


def test_formats_agree(checked):
    """URDF, MJCF and USD of one export read into the same joint and the same verdicts."""
    for kind in ("convex", "whole"):
        joints = [checked[(kind, f)].twin.scene.objects[0].part("drawer0").joint for f in TWIN_FILES]
        for j in joints[1:]:
            assert j.type == joints[0].type and j.limits == pytest.approx(joints[0].limits, abs=1e-6)
            assert j.axis == pytest.approx(joints[0].axis, abs=1e-6)
        pens = [penetration_by_partner(checked[(kind, f)])["ns/drawer0"].get("ns__base", 0.0) for f in TWIN_FILES]
        assert max(pens) - min(pens) < 1e-3


def test_check_cli_exit_codes_and_files(twin_pair, tmp_path, capsys):
    rc = main(["check", str(twin_pair["whole"] / TWIN_FILES["urdf"]), "--out", str(tmp_path / "whole"), "--quiet", "--no-pictures"])
    out = capsys.readouterr().out
    assert rc == 3 and "1 defect(s)" in out and "defect: link 'ns__base'" in out  # a defect: not verified (exit_codes.FLAGGED)
    assert "result: NOT VERIFIED" in out
    report = json.loads((tmp_path / "whole" / "twin.json").read_text())
    assert report["schema"] == "funart.twin_check" and not report["ok"] and report["collision"] == "source"
    [row] = report["joints"]
    assert row["joint"] == "ns/drawer0" and row["partners"][0]["link"] == "ns__base" and row["partners"][0]["rest_penetration_m"] > 0.1
    assert "## Your model: ns.urdf (urdf)" in (tmp_path / "whole" / "summary.md").read_text()
    rc = main(["check", str(twin_pair["convex"] / TWIN_FILES["usd"]), "--out", str(tmp_path / "convex"), "--quiet", "--no-pictures",
               "--plan", "ns/drawer0=0.15"])
    out = capsys.readouterr().out
    assert rc == 0 and "0 defect(s)" in out and "plan ns/drawer0 -> 0.15: free" in out and "result: VERIFIED: 1 of 1" in out


def test_plan_cli_on_a_twin(twin_pair, capsys):
    # the joint's own name works as well as the part name; 0.15 m out is free in both twins
    assert main(["plan", str(twin_pair["whole"] / TWIN_FILES["urdf"]), "ns/ns__drawer0=0.15", "--quiet"]) == 0
    assert "ns/drawer0 -> 0.15: free" in capsys.readouterr().out
    # pushed 5 cm in, the whole-mesh drawer is "free" beyond its 0.2 m overlap with the carcass hull at rest: the answer says so
    assert main(["plan", str(twin_pair["whole"] / TWIN_FILES["urdf"]), "ns/drawer0=-0.05", "--quiet"]) == 0
    assert "note: at the start ns/drawer0 already penetrates its surroundings by 2" in capsys.readouterr().out
    assert main(["plan", str(twin_pair["convex"] / TWIN_FILES["urdf"]), "ns/drawer0=-0.05", "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "BLOCKED" in out and "note:" not in out
    assert main(["plan", str(twin_pair["whole"] / TWIN_FILES["urdf"]), "ns/nope=0.1", "--quiet"]) == 2
    assert "no part, link or joint 'nope'" in capsys.readouterr().err


def test_import_keeps_the_collision_as_given(twin_pair, tmp_path, capsys):
    assert main(["assets", "import", str(twin_pair["whole"] / TWIN_FILES["mjcf"]), "--out", str(tmp_path), "--no-preview"]) == 0
    folder = tmp_path / "ns"
    assert (folder / "scene_graph.json").is_file() and (folder / "collision" / "collision.json").is_file()
    assert "not convex" in capsys.readouterr().out
    twin = load_twin(folder)
    assert twin.format == "folder" and sorted(twin.geometry) == ["ns__base__hull0", "ns__drawer0__hull0"]
    tr = check_twin(twin)
    assert [d.body for d in tr.defects] == ["base"]
    # --redecompose checks FunArt's decomposition of the visual meshes instead: no defect, and
    # the folder's own (whole-mesh) collision is only reported as not convex
    rc = main(["check", str(folder), "--out", str(tmp_path / "re"), "--quiet", "--no-pictures", "--redecompose", "--fast-collision",
               "--cache", str(twin_pair["whole"].parent / "coacd")])
    assert rc == 0
    report = json.loads((tmp_path / "re" / "twin.json").read_text())
    assert report["collision"] == "redecomposed" and report["defects"] == []
    assert sum(w["code"] == "nonconvex_collision" for w in report["warnings"]) == 2


def test_exported_scene_splits_into_its_objects(tmp_path):
    """A FunArt scene export (two objects and a room) read back as a twin: one object per body
    the world holds by a fixed joint, the same joints in every format, the room a static object."""
    from funart.export.bundle import export_scene
    from funart.export.collision import CollisionResult, SceneCollision
    from funart.export.fixtures import demo_scene

    scene = demo_scene()
    collision = SceneCollision()
    for obj in scene.objects:  # box assemblies: every connected component is convex
        for body, mesh in [("base", obj.base_mesh)] + [(p.name, p.mesh) for p in obj.parts]:
            collision.results[(obj.name, body)] = CollisionResult([c.convex_hull for c in mesh.split(only_watertight=False)], "none")
    export_scene(scene, collision, tmp_path, validate=False, agreement=False)
    swept = {}
    for fmt, rel in (("urdf", "urdf/scene.urdf"), ("mjcf", "mjcf/scene.xml"), ("usd", "usd/scene.usda")):
        twin = load_twin(tmp_path / rel)
        names = {o.name: sorted(p.name for p in o.parts) for o in twin.scene.objects}
        # the fixture's legacy knob *part* comes back as what CONVENTIONS makes it: a jointed FIE of the base
        assert names["cab"] == sorted(p.name for p in scene.object("cab").parts if p.label != "knob") and names["flapbox"] == ["flap"]
        assert [f.name for _, f in twin.scene.object("cab").jointed_fies] == ["knob"]
        static = [n for n in names if n not in ("cab", "flapbox")]
        assert len(static) == 1 and names[static[0]] == [] and static[0] != "room"  # "room" is a MuJoCo geom prefix
        tr = check_twin(twin)
        swept[fmt] = sorted((j.object, j.part, j.joint_type) for j in [*tr.report.joints, *tr.report.fie_joints])
        assert tr.ok
    assert swept["urdf"] == swept["mjcf"] == swept["usd"] and len(swept["urdf"]) == 4


def test_same_verdicts_as_funart_scenes(tmp_path):
    """A FunArt object checked as a scene and read back from its export as a twin (same convex
    pieces): the same joints, flags, free ranges and confidences, in every format. The fixture's
    legacy knob part comes back as a jointed FIE (CONVENTIONS) and is swept as one: not compared."""
    from funart.export.bundle import export_scene
    from funart.export.collision import CollisionResult, SceneCollision
    from funart.export.fixtures import demo_cabinet
    from funart.scene import single_object_scene
    from funart.sim_check.runner import CheckConfig, check_scene

    scene = single_object_scene(demo_cabinet())
    obj = scene.objects[0]
    collision = SceneCollision({(obj.name, body): CollisionResult([c.convex_hull for c in mesh.split(only_watertight=False)], "none")
                                for body, mesh in [("base", obj.base_mesh)] + [(p.name, p.mesh) for p in obj.parts]})
    config = CheckConfig(include_room=False)
    reference = {j.part: j for j in check_scene(scene, collision, config).joints if obj.part(j.part).label != "knob"}
    export_scene(scene, collision, tmp_path, validate=False, agreement=False)
    for rel in ("urdf/cab/cab.urdf", "mjcf/scene.xml", "usd/scene.usda"):
        tr = check_twin(load_twin(tmp_path / rel))
        got = {j.part: j for j in tr.report.joints}
        assert sorted(got) == sorted(reference) and [j.part for j in tr.report.fie_joints] == ["knob"], rel
        for part, ref in reference.items():
            j = got[part]
            assert j.flags == ref.flags and j.free_range == pytest.approx(ref.free_range, abs=1e-4), (rel, part)
            assert j.confidence == pytest.approx(ref.confidence, abs=1e-3) and j.max_penetration_m == pytest.approx(ref.max_penetration_m, abs=1e-4)


def test_exported_jointed_fies_come_back_as_jointed_fies(tmp_path):
    """FunArt's exporters write a jointed FIE (a procedural oven's knobs) as a link {obj}__{fie} on
    its own joint: read back, in every format, each is again a jointed FIE of its owner with the
    FIE's joint type (never a part, nor a second FIE), and the check of the read-back twin does
    not flag the knobs for the owner's hulls that seat them at rest (it flagged every knob
    penetrating_at_rest by 20-27 mm when they came back as parts)."""
    from funart.export.bundle import export_scene
    from funart.export.collision import CollisionResult, SceneCollision
    from funart.procgen import generate_object
    from funart.scene import single_object_scene

    obj = generate_object("oven", 0, name="ov")
    knobs = {f.name: (f.joint.parent, f.joint.type) for _, f in obj.jointed_fies}
    assert knobs and {t for _, t in knobs.values()} == {"continuous"}
    collision = SceneCollision({(obj.name, body): CollisionResult([c.convex_hull for c in mesh.split(only_watertight=False)], "none")
                                for body, mesh in [("base", obj.base_mesh)] + [(p.name, p.mesh) for p in obj.parts]})
    export_scene(single_object_scene(obj), collision, tmp_path, validate=False, agreement=False)
    for rel in ("urdf/ov/ov.urdf", "mjcf/scene.xml", "usd/scene.usda"):
        got = load_twin(tmp_path / rel).scene.objects[0]
        assert not [p for p in got.parts if p.name in knobs], rel
        assert {f.name: (f.joint.parent, f.joint.type) for _, f in got.jointed_fies} == knobs, rel
        assert sorted(f.name for _, f in got.all_fies if f.label == "knob") == sorted(knobs), rel
    tr = check_twin(load_twin(tmp_path / "urdf/ov/ov.urdf"))
    swept = {j.part: j for j in tr.report.fie_joints}
    assert sorted(swept) == sorted(knobs)
    assert not [(name, j.flags) for name, j in swept.items() if {"penetrating_at_rest", "opens_into_parent"} & set(j.flags)]


def test_twin_options_are_refused_on_funart_scenes(twin_pair, tmp_path, capsys):
    from funart.export.fixtures import demo_cabinet
    from funart.scene import single_object_scene, write_scene

    write_scene(single_object_scene(demo_cabinet()), tmp_path / "scene")
    for argv in (["check", str(tmp_path / "scene"), "--out", str(tmp_path / "out"), "--redecompose"],
                 ["plan", str(tmp_path / "scene"), "cab/drawer=0.1", "--package-dir", f"x={tmp_path}"],
                 ["plan", str(twin_pair["convex"] / TWIN_FILES["mjcf"]), "ns/drawer0=0.1", "--concavity-mm", "5"]):
        assert main(argv) == 2
        assert "only for your own twin" in capsys.readouterr().err


@pytest.mark.parametrize("fmt", ["urdf", "usd"])
def test_twin_motions_are_checked_before_any_work(fmt, twin_pair, tmp_path, capsys):
    """plan / check --plan on a twin: names and values are checked before the collision model
    (--redecompose would decompose into --cache: nothing is written there)."""
    twin = str(twin_pair["whole"] / TWIN_FILES[fmt])
    cache = tmp_path / "cache"
    cases = [("nope/drawer0=0.1", "the scene has no object nope; its objects: ns"),
             ("ns/nope=0.1", "no part, link or joint 'nope'"),
             ("ns/ns__drawer0=5", "far outside the joint's range")]
    for motion, message in cases:
        for argv in (["plan", twin, motion], ["check", twin, "--out", str(tmp_path / "o"), "--plan", motion]):
            assert main([*argv, "--redecompose", "--cache", str(cache), "--quiet"]) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and message in err[0], err
            assert not cache.exists() and not (tmp_path / "o").exists()


def test_exported_mjcf_motions_are_checked_like_a_scenes(twin_pair, capsys):
    """funart plan on a FunArt-exported MJCF (read by its naming contract): a value far outside the
    joint's range is refused in one line, as for the scene it came from."""
    mjcf = str(twin_pair["convex"] / TWIN_FILES["mjcf"])
    for motion, message in (("ns/drawer0=5", "5 m is far outside the joint's range"), ("ns/nope=0.1", "has no joint 'ns__nope'")):
        assert main(["plan", mjcf, motion, "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert main(["plan", mjcf, "ns/drawer0=0.1", "--quiet"]) in (0, 1)  # answered
    capsys.readouterr()
