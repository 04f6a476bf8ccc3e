"""Jointed FIEs (knobs, rockers, buttons, lever handles) swept like part joints, on both engines,
written back to the FIE and counted in the run report's verdict."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from funart.export.collision import FAST_CONFIG, CollisionResult, SceneCollision, decompose_scene
from funart.export.voxels import ObjectVoxels
from funart.scene import ArticulatedObject, FunctionalElement, Grounding, Joint, Part, SceneGraph, load_scene, save_scene, single_object_scene
from funart.sim_check.runner import CheckConfig, check_scene, write_back

CFG = CheckConfig(include_room=False)


def _box(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2))


def _hulls(scene: SceneGraph) -> SceneCollision:
    """One convex hull per connected component of each body (the owner's include its elements)."""
    out = SceneCollision()
    for obj in scene.objects:
        for body, mesh in [("base", obj.base_mesh)] + [(p.name, p.mesh) for p in obj.parts]:
            hulls = [c.convex_hull for c in mesh.split(only_watertight=False)] if mesh is not None else []
            out.results[(obj.name, body)] = CollisionResult(hulls, "convex")
    return out


def _oven(stopper: bool) -> ArticulatedObject:
    """A box with a knob on the base and a lever handle on the door; ``stopper``: a block on the
    door above the lever's tip, in the way of its turn."""
    body = trimesh.util.concatenate([_box((-0.3, -0.25, 0.0), (0.3, 0.25, 0.9)), _box((0.2, -0.29, 0.8), (0.26, -0.255, 0.86))])
    knob = FunctionalElement("knob0", "knob", face_indices=np.arange(12, 24), joint=Joint("continuous", (0, -1, 0), (0.23, -0.27, 0.83)))
    door = [_box((-0.29, -0.28, 0.02), (0.29, -0.255, 0.7)), _box((-0.2, -0.33, 0.6), (0.2, -0.285, 0.64))]
    if stopper:
        door.append(_box((0.1, -0.33, 0.655), (0.2, -0.285, 0.69)))
    lever = FunctionalElement("lever0", "handle", face_indices=np.arange(12, 24),
                              joint=Joint("revolute", (0, -1, 0), (-0.2, -0.3, 0.62), 0.0, 0.6, parent="door0"))
    door_part = Part("door0", "door", Joint("revolute", (1, 0, 0), (0.0, -0.27, 0.02), 0.0, 1.5), mesh=trimesh.util.concatenate(door), fies=[lever])
    return ArticulatedObject("oven", "oven", base_mesh=body, parts=[door_part], base_fies=[knob])


def _run_report(scene: SceneGraph) -> dict:
    """The run report (``funart run``'s report.json) of a checked scene."""
    from pathlib import Path

    from funart.pipeline.config import RunConfig
    from funart.pipeline.report import build_report

    return build_report(Path("seq"), RunConfig(), [], scene, [], None)


def test_fie_joints_are_swept_in_mujoco_and_written_back(tmp_path):
    scene = SceneGraph("s", [_oven(stopper=False)])
    report = check_scene(scene, _hulls(scene), CFG)
    assert [j.part for j in report.joints] == ["door0"]  # parts only: FIEs are never movable parts
    fies = {j.part: j for j in report.fie_joints}
    assert set(fies) == {"knob0", "lever0"} and report.objects[0].fie_skipped == {}
    assert fies["knob0"].free_range == pytest.approx((-np.pi, np.pi)) and fies["knob0"].flags == ()
    assert fies["lever0"].free_range == pytest.approx((0.0, 0.6)) and fies["lever0"].flags == ()
    assert fies["knob0"].notes["owner_hulls_ignored"] == 2  # its own copy in the base's hulls and the box it sits on
    write_back(scene, report)
    obj = scene.objects[0]
    for _, fie in obj.jointed_fies:
        record = fie.extras["sim_check"]
        assert record["confidence"] == fies[fie.name].confidence > 0.9 and record["flags"] == []
    save_scene(scene, tmp_path / "s")
    assert load_scene(tmp_path / "s").objects[0].base_fies[0].extras["sim_check"]["confidence"] == fies["knob0"].confidence
    run = _run_report(scene)
    assert [r["verdict"] for r in run["objects"][0]["fie_joints"]] == ["verified", "verified"] and run["verdict"]["verified"] == 3


def test_a_blocked_fie_joint_is_flagged_and_counted():
    scene = SceneGraph("s", [_oven(stopper=True)])
    report = check_scene(scene, _hulls(scene), CFG)
    lever = next(j for j in report.fie_joints if j.part == "lever0")
    assert lever.first_contact_upper is not None and lever.first_contact_upper.partner == "oven__door0"
    assert 0.03 < lever.free_range[1] < 0.06 and lever.flags and lever.confidence < 0.5, (lever.free_range, lever.flags)  # the tip (0.4 m out) rises 1.5 cm
    write_back(scene, report)
    v = _run_report(scene)["verdict"]
    assert v["status"] == "flagged" and v["flagged"] == 1 and v["joints"] == 3


def test_procedural_knobs_swept_and_rockers_not_checked_with_reason(tmp_path):
    from funart.procgen import generate_object

    oven = generate_object("oven", 0, name="oven")
    switch = generate_object("light_switch", 0, name="switch")
    switch.T_world_obj = np.array(switch.T_world_obj)
    switch.T_world_obj[0, 3] += 3.0  # apart from the oven
    scene = SceneGraph("s", [oven, switch])
    report = check_scene(scene, decompose_scene(scene, FAST_CONFIG, cache_dir=tmp_path, progress=False), CFG)
    knobs = [j for j in report.fie_joints if j.object == "oven"]
    assert sorted(j.part for j in knobs) == sorted(f.name for _, f in oven.jointed_fies) and len(knobs) == 4
    assert all(j.flags == () and j.free_fraction == 1.0 for j in knobs), [(j.part, j.flags) for j in knobs]
    skipped = report.objects[1].fie_skipped
    assert sorted(skipped) == sorted(f.name for _, f in switch.jointed_fies) and all("mm" in r and "not checked" in r for r in skipped.values())
    write_back(scene, report)
    assert all("not_checked" in f.extras["sim_check"] for _, f in switch.jointed_fies)
    v = _run_report(scene)["verdict"]
    assert v["not_checked"] == 2 and v["status"] == "not checked"


def test_fie_joints_on_cells_and_mask_only_fies_without_cells():
    """A mask-only panel: a knob and a lever with their own O-Voxel cells are swept on cells
    (the lever runs into a stop); a jointed FIE with no cells of its own is not checked."""
    h = 0.01
    grid = lambda lo, hi: np.stack(np.meshgrid(*[np.arange(a, b, h) + h / 2 for a, b in zip(lo, hi)], indexing="ij"), -1).reshape(-1, 3)  # noqa: E731
    blocks = {"base": grid((-0.1, 0.0, 0.0), (0.1, 0.05, 0.2)), "knob": grid((-0.02, -0.02, 0.14), (0.02, 0.0, 0.18)),
              "lever": grid((-0.08, -0.02, 0.04), (0.0, -0.02 + h, 0.05)), "stop": grid((-0.03, -0.02, 0.06), (0.0, 0.0, 0.08))}
    centres = np.concatenate(list(blocks.values()))
    start = np.cumsum([0] + [len(b) for b in blocks.values()])
    idx = {k: np.arange(start[i], start[i + 1]) for i, k in enumerate(blocks)}

    def fie(name, label, cells, joint):
        g = Grounding.from_points(centres[cells], cells, "ovoxel") if cells is not None else None
        return FunctionalElement(name, label, grounding=g, joint=joint)

    panel = ArticulatedObject("panel", "other", base_fies=[
        fie("knob0", "knob", idx["knob"], Joint("continuous", (0, -1, 0), (0.0, -0.01, 0.16))),
        fie("lever0", "handle", idx["lever"], Joint("revolute", (0, -1, 0), (-0.075, -0.015, 0.045), 0.0, 1.0)),
        fie("ghost0", "knob", None, Joint("continuous", (0, -1, 0), (0.05, -0.01, 0.1))),
    ])
    scene = SceneGraph("s", [panel])
    report = check_scene(scene, None, CFG, voxels={"panel": ObjectVoxels(centres, h)})
    assert report.model["engine"] == "cells"
    fies = {j.part: j for j in report.fie_joints}
    assert set(fies) == {"knob0", "lever0"} and "no O-Voxel cells of its own" in report.objects[0].fie_skipped["ghost0"]
    assert fies["knob0"].free_fraction == 1.0 and fies["knob0"].flags == ()
    assert fies["lever0"].free_range[1] < 0.2 and "blocked_near_rest" in fies["lever0"].flags and fies["lever0"].confidence < 0.5
    write_back(scene, report)
    assert "not_checked" in panel.base_fies[2].extras["sim_check"] and panel.base_fies[1].extras["sim_check"]["flags"]


@pytest.mark.shared
def test_partnet_mobility_cooktop_knobs_are_swept(partnet_dir, tmp_path):
    """PartNet-Mobility 102055 (a cooktop: four continuous knobs and nothing that opens)."""
    from funart.datasets.partnet_mobility import load_partnet_mobility

    if not (partnet_dir / "102055").is_dir():
        pytest.skip("PartNet-Mobility 102055 not in the shared data")
    scene = single_object_scene(load_partnet_mobility(partnet_dir / "102055"))
    report = check_scene(scene, decompose_scene(scene, FAST_CONFIG, cache_dir=tmp_path, progress=False), CFG)
    names = sorted(f.name for _, f in scene.objects[0].jointed_fies)
    assert report.joints == [] and sorted([j.part for j in report.fie_joints] + list(report.objects[0].fie_skipped)) == names
    assert len(report.fie_joints) == 4 and all(j.free_fraction == 1.0 and j.flags == () for j in report.fie_joints), [(j.part, j.flags) for j in report.fie_joints]
    assert all(j.notes["owner_hulls_ignored"] > 0 for j in report.fie_joints)  # the base's hulls wrap each knob
    write_back(scene, report)
    assert all("confidence" in f.extras["sim_check"] for _, f in scene.objects[0].jointed_fies)


def test_summary_lists_fie_joints_and_why_not_checked(tmp_path):
    from funart.sim_check.report import write_report

    oven = _oven(stopper=False)
    oven.base_fies.append(FunctionalElement("ghost0", "knob", joint=Joint("continuous", (0, -1, 0), (0.0, -0.26, 0.5))))
    scene = SceneGraph("s", [oven])
    report = check_scene(scene, _hulls(scene), CFG)
    write_report(report, scene, tmp_path, pictures=False)
    text = (tmp_path / "summary.md").read_text()
    assert "oven/knob0 (FIE)" in text and "oven/lever0 (FIE)" in text and "Jointed FIEs: 2 joints swept, 0 flagged, 1 not checked." in text
    assert "- oven/ghost0: no face region" in text
    import json

    assert {j["part"] for j in json.loads((tmp_path / "report.json").read_text())["objects"][0]["fie_joints"]} == {"knob0", "lever0"}


def test_an_fie_mask_outside_the_cells_is_one_named_error():
    from funart.errors import SimCheckError

    centres = np.stack(np.meshgrid(*[np.arange(0, 0.05, 0.01) + 0.005] * 3, indexing="ij"), -1).reshape(-1, 3)
    bad = np.array([3, 999])
    knob = FunctionalElement("knob0", "knob", grounding=Grounding((0, 0, 0), (0.05, 0.05, 0.05), bad, "ovoxel"),
                             joint=Joint("continuous", (0, -1, 0), (0.02, 0.0, 0.02)))
    scene = SceneGraph("s", [ArticulatedObject("panel", "other", base_fies=[knob])])
    with pytest.raises(SimCheckError, match=r"panel/knob0.grounding.mask: index 999 out of range for 125 O-Voxel cells"):
        check_scene(scene, None, CFG, voxels={"panel": ObjectVoxels(centres, 0.01)})


def test_the_motion_prior_counts_jointed_fie_joints_by_their_own_label():
    from funart.sim_check.priors import ground_truth_samples

    samples = ground_truth_samples([_oven(stopper=False)])
    assert ("oven", "door", "hinge_horizontal") in samples  # the door, a movable part
    assert ("oven", "knob", "spin") in samples  # the knob turns about its own axis, out of the front
    assert {label for _, label, _ in samples} == {"door", "knob", "handle"}
