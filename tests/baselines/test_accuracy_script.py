"""``benchmarks/accuracy.py --smoke`` end to end: a tiny random SC-VAE + predictor, and the baseline."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from _helpers import benchmark_script, tiny_random_model

def _accuracy_module():
    return benchmark_script("accuracy")


_tiny_weights = tiny_random_model


def test_smoke_run_with_a_tiny_random_model(tmp_path, capsys):
    pytest.importorskip("funart.backbone")
    acc = _accuracy_module()
    bb, weights = _tiny_weights(tmp_path / "w")
    out = tmp_path / "out"
    rc = acc.main(["--split", "funart-synth-val", "--smoke", "--method", "funart", "--weights", str(weights), "--backbone", str(bb),
                   "--preset", "tiny", "--resolution", "32", "--rescore-sim", "--out", str(out), "--quiet"])
    assert rc == 0
    printed = capsys.readouterr().out
    for table in ("Movable-part segmentation", "Articulation (AP50)", "Interactable segmentation"):
        assert printed.count(table) == 4  # both settings, predictor and fused scores
    data = json.loads((out / "accuracy.json").read_text())
    meta = data["meta"]
    assert meta["git_commit"] and meta["date_utc"] and meta["machine"]["cpus"] and "--smoke" in meta["command"]
    assert meta["split"]["name"] == "funart-synth-val" and meta["split"]["smoke"] and meta["method"]["preset"] == "tiny"
    for setting in ("gt-objects", "reconstructed"):
        entry = data["settings"][setting]
        assert entry["num_items"] >= 1 and not entry["errors"], entry["errors"]
        assert {"segmentation", "articulation", "interactable", "motion_range"} <= set(entry["report"])
        assert "report_sim" in entry
        assert (out / f"{setting}.md").is_file() and (out / f"{setting}_sim.json").is_file()
    assert data["settings"]["reconstructed"]["items"][0]["association"][0]["agrees"]
    assert "commit" in (out / "accuracy.md").read_text()


def test_geometric_baseline_on_the_smoke_objects(tmp_path, capsys):
    acc = _accuracy_module()
    assert acc.main(["--split", "funart-synth-val", "--smoke", "--setting", "gt-objects", "--method", "geometric", "--out", str(tmp_path), "--quiet"]) == 0
    report = json.loads((tmp_path / "accuracy.json").read_text())["settings"]["gt-objects"]["report"]
    assert report["segmentation"]["mean"]["AP50"] > 0.5  # base cabinet, drawer chest, microwave: mostly found
    capsys.readouterr()


def test_repair_tables_on_the_smoke_objects(tmp_path, capsys):
    """--repair scores the same predictions again after the simulation-backed joint repair."""
    acc = _accuracy_module()
    assert acc.main(["--split", "funart-synth-val", "--smoke", "--setting", "gt-objects", "--method", "geometric", "--resolution", "64",
                     "--repair", "--out", str(tmp_path), "--quiet"]) == 0
    entry = json.loads((tmp_path / "accuracy.json").read_text())["settings"]["gt-objects"]
    rep = entry["repair"]
    assert rep["judged"] > 0 and 0 <= rep["repaired"] <= rep["judged"]
    assert rep["fixed"] >= 0 and rep["broken"] >= 0 and rep["tp_judged"] >= rep.get("tp_alternative_as_high", 0)
    assert "report_repair" in entry and (tmp_path / "gt-objects_repair.json").is_file()
    assert f"repair: {rep['repaired']} of {rep['judged']} predicted joints repaired" in capsys.readouterr().out


def test_decoder_merged_with_the_rules_on_the_smoke_objects(tmp_path, capsys):
    pytest.importorskip("funart.backbone")
    from funart.errors import InputError

    acc = _accuracy_module()
    bb, weights = _tiny_weights(tmp_path / "w")
    common = ["--split", "funart-synth-val", "--smoke", "--setting", "gt-objects", "--weights", str(weights), "--backbone", str(bb),
              "--preset", "tiny", "--resolution", "32", "--quiet"]
    assert acc.main([*common, "--method", "funart+geometric", "--merge", "decoder_weight_mesh=0.5", "--out", str(tmp_path / "m")]) == 0
    data = json.loads((tmp_path / "m" / "accuracy.json").read_text())
    assert data["meta"]["method"]["name"] == "funart+geometric" and data["meta"]["method"]["merge"]["decoder_weight_mesh"] == 0.5
    assert acc.main([*common, "--method", "funart", "--out", str(tmp_path / "d")]) == 0
    alone = json.loads((tmp_path / "d" / "accuracy.json").read_text())
    ap50 = lambda d: d["settings"]["gt-objects"]["report"]["segmentation"]["mean"]["AP50"]  # noqa: E731
    assert ap50(data) > ap50(alone) + 0.1  # the rules' parts survive a random decoder and add what it misses
    with pytest.raises(InputError, match="--merge 'weight=1': expected FIELD=VALUE"):
        acc.main([*common, "--method", "funart+geometric", "--merge", "weight=1", "--out", str(tmp_path / "x")])
    with pytest.raises(InputError, match="--merge applies to --method funart\\+geometric"):
        acc.main([*common, "--method", "funart", "--merge", "decoder_weight_mesh=0.5", "--out", str(tmp_path / "x")])
    capsys.readouterr()


def test_missing_weights_are_named(tmp_path):
    acc = _accuracy_module()
    from funart.errors import InputError

    with pytest.raises(InputError, match="nope.safetensors not found"):
        acc.main(["--split", "funart-synth-val", "--smoke", "--method", "funart", "--weights", str(tmp_path / "nope.safetensors"), "--out", str(tmp_path)])


def _articulate3d_layout(scene, folder: Path, capture) -> None:
    """A procedural scene written in the Articulate3D layout (USD parts + articulation JSON + scan
    points) with its virtual capture as the scan's posed RGB-D sequence (``rgbd/``)."""
    import numpy as np
    import trimesh
    from pxr import Sdf, Usd, UsdGeom

    from funart.capture import capture_to_disk
    from funart.geometry import transform_points

    folder.mkdir(parents=True)
    rng = np.random.default_rng(0)

    def samples(mesh, T):
        pts, _ = trimesh.sample.sample_surface(mesh, max(200, int(mesh.area / 1e-4)), seed=0)
        return transform_points(T, pts)

    stage = Usd.Stage.CreateNew(str(folder / "scan0.usda"))
    UsdGeom.Xform.Define(stage, "/Scene")
    artic, scan, pid = [], [], 1

    def prim(path, pts, **flags):
        m = UsdGeom.Mesh.Define(stage, path)
        m.CreatePointsAttr([tuple(p) for p in pts])
        for k, v in flags.items():
            m.GetPrim().CreateAttribute(k, Sdf.ValueTypeNames.Bool).Set(v)

    for obj in scene.objects:
        T = obj.T_world_obj
        base_pid, pid = pid, pid + 1
        base = samples(obj.base_mesh, T)
        scan.append(base)
        prim(f"/Scene/{obj.name}_{base_pid}", base)
        for part in obj.parts:
            pts = samples(part.mesh, T)
            scan.append(pts)
            ppid, pid = pid, pid + 1
            path = f"/Scene/{obj.name}_{base_pid}/{part.name}_{ppid}"
            prim(path, pts, movable=part.kind != "fixed")
            if part.kind != "fixed":
                o = transform_points(T, np.array([part.joint.origin]))[0]
                artic.append({"pid": ppid, "type": "rotation" if part.kind == "rotational" else "translation",
                              "axis": (T[:3, :3] @ part.joint.axis_array).tolist(), "origin": o.tolist()})
            for fie in part.fies:
                sub = part.mesh.submesh([fie.face_indices], append=True)
                fpid, pid = pid, pid + 1
                prim(f"{path}/{fie.name}_{fpid}", samples(sub, T), interactable=True)
    stage.GetRootLayer().Save()
    (folder / "scan0_artic.json").write_text(json.dumps({"data": {"articulations": artic}}))
    pts = np.concatenate(scan) + rng.normal(0, 1e-4, (sum(len(s) for s in scan), 3))
    trimesh.PointCloud(pts).export(folder / "mesh_aligned_0.05.ply")
    capture_to_disk(scene, folder / "rgbd", capture)


@pytest.mark.slow
def test_articulate3d_split_runs_unchanged(tmp_path, capsys):
    """``--split articulate3d:<root>``: the scan's sequence reconstructed, scored on the scan's points."""
    from funart.capture import CaptureConfig
    from funart.datasets.articulate3d import read_articulate3d_scene
    from funart.procgen import generate_scene

    scene = generate_scene(200000, n_objects=1)
    _articulate3d_layout(scene, tmp_path / "a3d" / "scans" / "scan0", CaptureConfig(frames=12, width=160, height=120, seed=0))
    a3d = read_articulate3d_scene(tmp_path / "a3d" / "scans" / "scan0")
    assert a3d.parts  # movable parts with interactables below them
    acc = _accuracy_module()
    out = tmp_path / "out"
    assert acc.main(["--split", f"articulate3d:{tmp_path / 'a3d'}", "--method", "geometric", "--min-frames", "1", "--out", str(out), "--quiet"]) == 0
    data = json.loads((out / "accuracy.json").read_text())
    assert list(data["settings"]) == ["reconstructed"]
    entry = data["settings"]["reconstructed"]
    assert entry["num_items"] == 1 and not entry["errors"], entry["errors"]
    assert entry["items"][0]["cells"] > 0 and entry["items"][0]["gt_parts"] == len(a3d.parts)
    capsys.readouterr()
