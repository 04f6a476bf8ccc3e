"""Cell sweeps (funart.sim_check.cells): mask-only predicted parts judged on their O-Voxel cells."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from funart.errors import SimCheckError
from funart.scene import SceneGraph, Scores
from funart.sim_check.calibration import corrupt_joint
from funart.sim_check.cells import CellConfig, CellObject, CellWorld
from funart.sim_check.runner import CheckConfig, check_scene

CFG = CheckConfig(include_room=False)


@pytest.fixture(scope="module")
def oracle():
    """The GT base cabinet's parts written as a mask-only prediction on its O-Voxel (R = 32)."""
    from funart.baselines.oracle import oracle_prediction
    from funart.eval.convert import gt_object_ovoxel
    from funart.export.voxels import ObjectVoxels
    from funart.ovoxel import transfer_labels
    from funart.procgen import generate_object

    gt = generate_object("base_cabinet", 0, name="cab")
    ov = gt_object_ovoxel(gt, 32)
    pred = oracle_prediction(gt, ov, transfer_labels(ov, gt, 2 * ov.voxel_size_m))
    pred = replace(pred, parts=[replace(p, scores=Scores(predictor=0.7)) for p in pred.parts])
    return pred, {pred.name: ObjectVoxels.from_ovoxel(ov)}


def test_right_joints_on_cells_are_free_where_cell_boxes_in_mujoco_block(oracle, tmp_path):
    """The seam model: cells touching their parent at rest are expected; the same cells as
    MuJoCo boxes touch everywhere and block every joint next to rest."""
    from funart.export.collision import FAST_CONFIG, decompose_scene

    pred, voxels = oracle
    scene = SceneGraph("s", [pred])
    cells = check_scene(scene, None, CFG, voxels=voxels)
    assert cells.model["engine"] == "cells" and cells.model["cells"] == len(voxels[pred.name].centres)
    assert len(cells.joints) == len(pred.movable_parts) == 3
    for js in cells.joints:
        assert js.flags == () and js.confidence > 0.9 and js.free_fraction == 1.0, (js.part, js.flags)
    from funart.sim_check.report import write_report

    write_report(cells, scene, tmp_path, pictures=False)
    assert f"swept on {cells.model['cells']} O-Voxel cells" in (tmp_path / "summary.md").read_text()
    boxes = check_scene(scene, decompose_scene(scene, FAST_CONFIG, progress=False, voxels=voxels), replace(CFG, engine="mujoco"))
    assert boxes.model["engine"] == "mujoco"
    assert all("blocked_near_rest" in js.flags for js in boxes.joints)


def test_wrong_joints_on_cells_are_caught(oracle):
    pred, voxels = oracle
    rng = np.random.default_rng(0)
    for kind in ("range_reversed", "axis_rot90_a"):
        bad = replace(pred, parts=[replace(p, joint=corrupt_joint(p.joint, None, kind, rng)) for p in pred.parts])
        rep = check_scene(SceneGraph("s", [bad]), None, CFG, voxels=voxels)
        assert all(js.confidence < 0.5 for js in rep.joints), (kind, [(js.part, js.flags) for js in rep.joints])
    # a reversed drawer is pushed into the carcass: blocked next to rest, the mirror is free
    drawer = next(js for js in rep.joints if js.part.startswith("drawer"))
    assert drawer.joint_type == "prismatic"


def test_direction_is_resolved_on_cells(oracle):
    """A predicted drawer's span given the wrong way round ([-span, 0]) is rewritten to open outward."""
    pred, voxels = oracle
    drawer = next(p for p in pred.parts if p.label == "drawer")
    rev = replace(pred, parts=[replace(p, joint=p.joint.with_limits(-p.joint.upper, 0.0)) if p is drawer else p for p in pred.parts])
    rep = check_scene(SceneGraph("s", [rev]), None, replace(CFG, resolve_direction=True), voxels=voxels)
    js = rep.joint(pred.name, drawer.name)
    d = js.notes["direction"]
    assert d["changed"] and not d["flipped"] and (d["lower"], d["upper"]) == (0.0, drawer.joint.upper)
    assert js.flags == () and js.confidence > 0.9 and (js.lower, js.upper) == (0.0, drawer.joint.upper)
    turned = replace(rev, parts=[replace(p, joint=replace(p.joint, axis=tuple(-a for a in p.joint.axis))) if p.name == drawer.name else p
                                 for p in rev.parts])  # the opposite axis with [-span, 0] opens inward along it: flipped
    d = check_scene(SceneGraph("s", [turned]), None, replace(CFG, resolve_direction=True), voxels=voxels).joint(pred.name, drawer.name).notes["direction"]
    assert d["flipped"] and np.dot(d["axis"], drawer.joint.axis) == pytest.approx(1.0)


def test_two_predictions_of_one_part_the_less_confident_penetrates_at_rest(oracle):
    pred, voxels = oracle
    d0, d1 = [p for p in pred.parts if p.label == "door"]
    twin = replace(d0, name="door_twin", grounding=replace(d0.grounding, mask=np.asarray(d0.grounding.mask)[5:]))  # one door, predicted twice
    dup = replace(pred, parts=[*pred.parts, twin])
    rep = check_scene(SceneGraph("s", [dup]), None, CFG, voxels=voxels)
    js = rep.joint(pred.name, "door_twin")
    assert "penetrating_at_rest" in js.flags and js.notes["duplicate_iou"] > 0.9
    # the cells both claim stay with the more confident part (equal scores: the earlier one)
    first = rep.joint(pred.name, d0.name)
    assert "penetrating_at_rest" not in first.flags and first.notes["duplicate_iou"] == 0.0 and first.notes["rest_overlap_cells"]
    surer = replace(dup, parts=[replace(p, scores=Scores(predictor=0.9)) if p.name == "door_twin" else p for p in dup.parts])
    rep = check_scene(SceneGraph("s", [surer]), None, CFG, voxels=voxels)
    assert "penetrating_at_rest" in rep.joint(pred.name, d0.name).flags and "penetrating_at_rest" not in rep.joint(pred.name, "door_twin").flags
    # a panel over the whole front is another hypothesis: no door is its duplicate (IoU about a third)
    front = np.unique(np.concatenate([p.grounding.mask for p in pred.parts]))
    panel = replace(d1, name="panel", grounding=replace(d1.grounding, mask=front), scores=Scores(predictor=0.9))
    rep = check_scene(SceneGraph("s", [replace(pred, parts=[*pred.parts, panel])]), None, CFG, voxels=voxels)
    for d in (d0, d1):
        js = rep.joint(pred.name, d.name)
        assert "penetrating_at_rest" not in js.flags and 0.2 < js.notes["duplicate_iou"] < 0.45


def test_the_seam_is_not_an_obstacle(oracle):
    """The front layer of a door's top rows labelled base (interface cells given to the wrong
    body) blocks the door unless the seam is left out; the frame around it still counts."""
    from funart.sim_check.cells import CellConfig

    pred, voxels = oracle
    door = pred.parts[0]
    mask, h = door.grounding.mask, voxels[pred.name].voxel_size_m
    c = voxels[pred.name].centres[mask]
    given_away = (c[:, 2] > c[:, 2].max() - 3.5 * h) & (c[:, 1] < c[:, 1].min() + 0.5 * h)
    assert 20 < given_away.sum() < 0.2 * len(mask)
    noisy = replace(pred, parts=[replace(door, grounding=replace(door.grounding, mask=mask[~given_away]))] + pred.parts[1:])
    scene = SceneGraph("s", [noisy])
    js = check_scene(scene, None, CFG, voxels=voxels).joint(pred.name, door.name)
    assert js.flags == () and js.notes["seam_cells"] >= given_away.sum()
    off = check_scene(scene, None, replace(CFG, cells=CellConfig(seam=False)), voxels=voxels).joint(pred.name, door.name)
    assert "collides_in_range" in off.flags and off.confidence < 0.5 and "seam_cells" not in off.notes
    # the seam does not free a wrong joint: the same door opening into the carcass is still blocked
    wrong = replace(noisy, parts=[replace(noisy.parts[0], joint=noisy.parts[0].joint.with_limits(-door.joint.upper, 0.0))] + noisy.parts[1:])
    assert check_scene(SceneGraph("s", [wrong]), None, CFG, voxels=voxels).joint(pred.name, door.name).confidence < 0.5


def test_unobserved_space_is_reported_not_judged(oracle):
    pred, voxels = oracle
    scene = SceneGraph("s", [pred])
    co = CellObject.from_voxels(pred, voxels[pred.name])
    unknown = np.ones(tuple(s + 40 for s in co.shape), dtype=bool)  # nothing was observed
    rep = check_scene(scene, None, CFG, voxels=voxels, unknown={pred.name: unknown})
    assert all(js.notes["unknown_fraction"] > 0.5 and js.flags == () for js in rep.joints)
    seen = check_scene(scene, None, CFG, voxels=voxels)
    assert "unknown_fraction" not in seen.joints[0].notes
    for js, ref in zip(rep.joints, seen.joints):  # free motion through unseen space is evidence of nothing: towards neutral
        u = js.notes["unknown_fraction"]
        assert js.notes["confidence_before_unobserved"] == pytest.approx(ref.confidence)
        assert js.confidence == pytest.approx((1 - u) * ref.confidence + u * 0.5) and js.confidence < ref.confidence


def test_unobserved_grid_marks_the_unseen_part_of_the_object_box(oracle):
    from funart.sim_check.cells import unobserved_grid

    pred, voxels = oracle
    co = CellObject.from_voxels(pred, voxels[pred.name])
    T = pred.T_world_obj
    front = float((co.centres @ T[:3, :3].T + T[:3, 3])[:, 1].min()) + 3 * co.h

    def seen(points):  # a capture that saw only the first three cell layers from the front (-y)
        return points[:, 1] < front

    grid = unobserved_grid(pred, voxels[pred.name], seen)
    assert grid.shape == co.shape and not grid[tuple(co.ijk.T)].any()  # a cell is never unobserved space
    assert grid[:, :3, :].sum() == 0 and grid[:, 3:, :].any()  # the box behind the seen front is
    rep = check_scene(SceneGraph("s", [pred]), None, CFG, voxels=voxels, unknown={pred.name: grid})
    drawer = next(js for js in rep.joints if js.joint_type == "prismatic")
    assert drawer.notes["unknown_fraction"] > 0.05  # pulled out, its back passes through the unseen interior
    # a scanned drawer is its front: pulled out past the carcass, it may still run on into the unseen box behind it
    front_only = [p.name for p in pred.parts if p.joint.type == "prismatic"][0]
    part = pred.part(front_only)
    cells = np.asarray(part.grounding.mask)
    y = co.centres[cells, 1]
    slab = cells[y <= y.min() + 0.5 * co.h]
    scan = replace(pred, parts=[replace(p, grounding=replace(p.grounding, mask=slab), joint=p.joint.with_limits(0.0, 0.5))
                                if p.name == front_only else p for p in pred.parts])
    far = check_scene(SceneGraph("s", [scan]), None, CFG, voxels=voxels).joint(pred.name, front_only)
    assert "leaves_parent" in far.flags  # judged as if the slab were all of the drawer
    hidden = check_scene(SceneGraph("s", [scan]), None, CFG, voxels=voxels, unknown={pred.name: grid}).joint(pred.name, front_only)
    assert hidden.notes["depth_unobserved"] > 0.5 and "leaves_parent" not in hidden.flags and "detaches_in_range" not in hidden.flags


def test_bad_cell_inputs_name_the_problem(oracle):
    pred, voxels = oracle
    ov = voxels[pred.name]
    with pytest.raises(SimCheckError, match="not on a lattice"):
        CellObject(pred, ov.centres + np.random.default_rng(0).normal(0, 0.3 * ov.voxel_size_m, ov.centres.shape), ov.voxel_size_m, {})
    with pytest.raises(SimCheckError, match="no O-Voxel cells"):
        CellObject(pred, np.zeros((0, 3)), ov.voxel_size_m, {})
    with pytest.raises(SimCheckError, match=r"unknown bodies lid9;"):
        CellObject(pred, ov.centres, ov.voxel_size_m, {"lid9": np.arange(3)})
    with pytest.raises(SimCheckError, match="missing for"):
        CellWorld.build(SceneGraph("s", [pred]), {})
    with pytest.raises(SimCheckError, match="step_cells"):
        CellConfig(step_cells=1.5)
    with pytest.raises(SimCheckError, match="engine"):
        CheckConfig(engine="physx")
    with pytest.raises(SimCheckError, match="collision hulls"):
        check_scene(SceneGraph("s", [pred]), None, replace(CFG, engine="mujoco"), voxels=voxels)


def test_a_gap_to_the_parent_detaches_only_where_it_was_seen(oracle):
    """``detached`` needs observed free space between part and parent: the same gap made of
    space the capture never observed (a door's edge seen only from the front) is no evidence."""
    pred, voxels = oracle
    co = CellObject.from_voxels(pred, voxels[pred.name])
    door = next(p for p in pred.parts if p.joint.type == "revolute")
    own = co.ijk[co.bodies[door.name]]
    near = np.zeros(len(co.centres), dtype=bool)  # base cells within two cells of the door
    base = co.bodies["base"]
    d = np.abs(co.ijk[base][:, None, :] - own[None, :, :]).max(-1).min(1)
    near[base[d <= 2]] = True
    keep = np.flatnonzero(~near)
    remap = np.full(len(co.centres), -1)
    remap[keep] = np.arange(len(keep))
    bodies = {b: remap[idx][remap[idx] >= 0] for b, idx in co.bodies.items()}
    scene = SceneGraph("s", [pred])
    gap = CellWorld(scene, {pred.name: CellObject(pred, co.centres[keep], co.h, bodies, unknown_origin=co.origin)})
    assert "detached" in check_scene(scene, None, CFG, sim=gap).joint(pred.name, door.name).flags
    unseen = np.zeros(co.shape, dtype=bool)
    unseen[tuple(co.ijk[near].T)] = True
    hidden = CellWorld(scene, {pred.name: CellObject(pred, co.centres[keep], co.h, bodies, unseen, co.origin)})
    js = check_scene(scene, None, CFG, sim=hidden).joint(pred.name, door.name)
    assert "detached" not in js.flags and js.rest_parent_distance_m <= CFG.detach_m


def _with_whole_top_lid(pred, voxels):
    """``pred`` without its drawer (its cells fall to the base) plus a predicted lid that is the
    cabinet's whole top layer of cells, hinged on its back edge: a fixed face that sweeps free."""
    from funart.scene import Joint

    c, h = np.asarray(voxels[pred.name].centres), voxels[pred.name].voxel_size_m
    parts = [p for p in pred.parts if p.label != "drawer"]
    claimed = np.concatenate([p.grounding.mask for p in parts])
    top = np.setdiff1d(np.flatnonzero(c[:, 2] > c[:, 2].max() - 0.5 * h), claimed)
    hi = c[top].max(0)
    door = parts[0]
    lid = replace(door, name="lid0", label="lid", grounding=replace(door.grounding, mask=top),
                  joint=Joint("revolute", (1.0, 0.0, 0.0), (0.0, float(hi[1] + 0.5 * h), float(hi[2] + 0.5 * h)), 0.0, 1.5, "base"))
    return replace(pred, parts=[*parts, lid])


def test_a_front_set_into_its_parent_is_framed_a_whole_face_is_not(oracle):
    """The framing evidence: a door's outline in its plane has the carcass beside it; a lid
    made of the whole top face has nothing beside it; cutting the carcass beside the door
    lowers its share; on a scanned object the share is not judged."""
    pred, voxels = oracle
    obj = _with_whole_top_lid(pred, voxels)
    co = CellObject.from_voxels(obj, voxels[pred.name])
    door = next(p for p in obj.parts if p.label == "door")
    front = np.array([0.0, -1.0, 0.0])  # the procedural cabinet opens towards -y
    assert co.framed_fraction(door.name, front) > 0.4
    assert co.framed_fraction("lid0", np.array([0.0, 0.0, 1.0])) < 0.05
    # cut the carcass cells beside the door's outline away: the door is no longer framed there
    ring = np.zeros(co.shape, dtype=bool)
    d = co.ijk[co.bodies[door.name]]
    for b, sign in ((0, -1), (0, 1), (2, -1), (2, 1)):
        q = d + sign * np.eye(3, dtype=np.int64)[b]
        ring[tuple(q[np.all((q >= 0) & (q < np.asarray(co.shape)), 1)].T)] = True
    base = co.bodies["base"]
    cut = CellObject(obj, co.centres, co.h, {**co.bodies, "base": base[~ring[tuple(co.ijk[base].T)]]})
    assert cut.framed_fraction(door.name, front) < co.framed_fraction(door.name, front) - 0.1  # the other door stays beside it
    # on a scan (an unobserved grid) the share is not judged
    scanned = CellObject.from_voxels(obj, voxels[pred.name], unknown=np.zeros(co.shape, dtype=bool))
    assert scanned.framed_fraction(door.name, front) is None


def test_an_unframed_free_sweep_scores_below_a_framed_one(oracle):
    """Both sweep free of contact; the whole top face scores below the framed doors (the
    framing term), the doors keep 1.0."""
    pred, voxels = oracle
    rep = check_scene(SceneGraph("s", [_with_whole_top_lid(pred, voxels)]), None, replace(CFG, resolve_direction=True), voxels=voxels)
    lid = rep.joint(pred.name, "lid0")
    doors = [js for js in rep.joints if js.part != "lid0"]
    assert lid.free_fraction == 1.0 and lid.notes["framed_fraction"] < 0.05
    assert all(js.free_fraction == 1.0 and js.confidence == pytest.approx(1.0) for js in doors), [(js.part, js.flags, js.confidence) for js in doors]
    assert lid.confidence < min(js.confidence for js in doors) - 0.05
