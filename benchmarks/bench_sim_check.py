"""Benchmark of funart.sim_check: does the simulation confidence separate correct from corrupted
joints, how long do sweeps take, and how does MuJoCo compare with trimesh/FCL on the same sweep.

    .venv/bin/python benchmarks/bench_sim_check.py [--smoke] [--seeds 0 1] [--partnet pm-val | ID ...] [--collision fast] [--engine cells [--resolution 64]] [--cache .cache/coacd]

Cases:
- ``auc``: ROC AUC (rank formula) of the simulation confidence, ground-truth joints of the
  procedural library (every category x seed) vs their corruptions
  (``funart.sim_check.calibration.CORRUPTIONS``); per corruption too; and on the held-out
  PartNet-Mobility objects (pm-val, ``funart.eval.splits.PM_HELDOUT_IDS``) when ../shared exists.
  ``gt_pass_rate@0.5``: the share of GT joints scored >= 0.5 (one minus the GT false-alarm rate).
  ``--engine cells``: the same cases with each GT part as its O-Voxel mask (the GT object's
  O-Voxel at ``--resolution``, ``funart.baselines.oracle``), swept on the cells as predicted
  parts are (``funart.sim_check.cells``); no CoACD.
- ``sweep_joint``: seconds per ground-truth joint (main sweep; and the whole check).
- ``predicted_*`` (``--predictions R``): the shipped predictor's joints on the PartNet-Mobility
  GT objects, swept as ``funart run`` sweeps them (cells, directions resolved) and labelled
  true / false positive by the evaluator: TP / FP AUC of the simulation confidence, the share
  of true positives flagged blocked or penetrating, sweep seconds per joint.
- ``repair_ap50_origin_axis_gain`` (``--repair R``): AP50 +origin+axis of the same predictor on the
  PartNet-Mobility GT objects at O-Voxel resolution R after minus before the simulation-backed
  joint repair (``funart.sim_check.repair``), with AP50 before / after and the repaired count.
- ``sample_mujoco`` / ``sample_fcl``: seconds per sample of the same sweep values with
  mj_kinematics + mj_collision (contacts within the probe) vs trimesh's CollisionManager
  (python-fcl) in_collision + min_distance over the same convex hulls; their ratio.
- ``scene_check``: seconds per scene (``funart.procgen.generate_scene``): build, compile, sweeps;
  and the agreement of the MuJoCo free ranges with the composer's exact-mesh (FCL) free ranges.

Prints a table and writes one JSON record per case (name, params, median, p90, git sha) to
``--out`` (default benchmarks/results/bench_sim_check.json). CoACD hulls are cached in --cache.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import sys
import time
from pathlib import Path

import numpy as np

from funart.provenance import git_sha

REPO = Path(__file__).resolve().parents[1]
log = logging.getLogger("bench_sim_check")


def stats(values) -> dict:
    v = np.asarray(list(values), dtype=np.float64)
    if len(v) == 0:
        return {"median": None, "p90": None, "n": 0}
    return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "mean": float(v.mean()), "n": int(len(v))}


# ------------------------------------------------------------------------------------------------
# FCL comparison: the same sweep values through trimesh's CollisionManager
# ------------------------------------------------------------------------------------------------
def fcl_sweep(obj, collision, part_name: str, values: np.ndarray, with_distance: bool) -> tuple[float, np.ndarray]:
    """(seconds per sample, (S,) bool new-pair collision) of an FCL sweep over ``values``.

    Static manager: every hull not in the moving subtree (object frame -> world); moving manager:
    the subtree's hulls. Per sample: set the moving transforms, in_collision_other (names), and
    with ``with_distance`` min_distance_other (the clearance). Pairs colliding at rest are
    subtracted, as in the MuJoCo sweep (FCL gives no usable depth between BVH meshes).
    """
    from trimesh.collision import CollisionManager

    from funart.procgen.collision import descendants

    moving_parts = descendants(obj, part_name)
    T_world = obj.T_world_obj
    static, moving = CollisionManager(), CollisionManager()
    for (o, body), res in collision.items():
        if o != obj.name:
            continue
        for i, h in enumerate(res.hulls):
            name = f"{body}__{i}"
            if body in moving_parts:
                moving.add_object(name, h, transform=T_world)
            else:
                static.add_object(name, h, transform=T_world)
    names = {p: [f"{p}__{i}" for i in range(len(collision.hulls(obj.name, p)))] for p in moving_parts}

    def pose(q):
        qs = {part_name: float(q)}
        for p in moving_parts:
            T = T_world @ obj.T_obj_part(p, qs)
            for n in names[p]:
                moving.set_transform(n, T)

    pose(0.0)
    _, rest_pairs = moving.in_collision_other(static, return_names=True)
    out = np.zeros(len(values), dtype=bool)
    t0 = time.perf_counter()
    for k, q in enumerate(values):
        pose(q)
        hit, pairs = moving.in_collision_other(static, return_names=True)
        if with_distance:
            moving.min_distance_other(static)
        out[k] = bool(hit and (set(pairs) - set(rest_pairs)))
    dt = (time.perf_counter() - t0) / max(len(values), 1)
    return dt, out


def mujoco_samples(sim, obj_name: str, part_name: str, values: np.ndarray, sign: float, config) -> tuple[float, np.ndarray]:
    """(seconds per sample, (S,) collided) of JointProbe.evaluate over the same values."""
    from funart.sim_check.sweep import JointProbe

    probe = JointProbe(sim, obj_name, part_name, config)
    out = np.zeros(len(values), dtype=bool)
    t0 = time.perf_counter()
    for k, q in enumerate(values):
        out[k] = probe.evaluate(sign * float(q)).collided
    dt = (time.perf_counter() - t0) / max(len(values), 1)
    probe.restore()
    return dt, out


# ------------------------------------------------------------------------------------------------
def library_objects(args):
    from funart.procgen import CATEGORIES, generate_object

    cats = args.categories or (list(CATEGORIES)[:1] if args.smoke else list(CATEGORIES))
    seeds = args.seeds[:1] if args.smoke else args.seeds
    return [generate_object(c, s, name=f"{c}_{s}") for c in cats for s in seeds]


def partnet_objects(ids) -> list:
    """PartNet-Mobility objects by id ("pm-val": the held-out ``PM_HELDOUT_IDS``); none without ../shared."""
    from funart.datasets.partnet_mobility import load_partnet_mobility
    from funart.eval.splits import PARTNET_DIR, PM_HELDOUT_IDS

    root = PARTNET_DIR
    if not ids or not (root / "INDEX.tsv").is_file():
        return []
    ids = [j for i in ids for j in (PM_HELDOUT_IDS if i == "pm-val" else [i])]
    out = []
    for i in ids:
        try:
            out.append(load_partnet_mobility(root / str(i), name=f"pm_{i}"))
        except Exception as exc:
            log.warning("partnet %s: %s", i, exc)
    return out


def auc_records(cases, prefix: str) -> list[dict]:
    from funart.sim_check.calibration import CORRUPTIONS
    from funart.sim_check.confidence import roc_auc

    recs = []
    y = np.array([c.label for c in cases])
    s = np.array([c.confidence for c in cases])
    if len(y) == 0 or y.min() == y.max():
        return recs
    gt = s[y == 1]
    recs.append({"name": f"{prefix}auc", "value": roc_auc(s, y), "n_correct": int(y.sum()), "n_wrong": int((1 - y).sum()),
                 "gt_conf_median": float(np.median(gt)), "gt_conf_min": float(gt.min()), "gt_pass_rate@0.5": float(np.mean(gt >= 0.5)),
                 "wrong_detect_rate@0.5": float(np.mean(s[y == 0] < 0.5))})
    for kind in CORRUPTIONS:
        sel = np.array([c.variant in ("gt", kind) for c in cases])
        yk, sk = y[sel], s[sel]
        if yk.min() == yk.max():
            continue
        recs.append({"name": f"{prefix}auc_{kind}", "value": roc_auc(sk, yk), "n_wrong": int((1 - yk).sum()),
                     "wrong_detect_rate@0.5": float(np.mean(sk[yk == 0] < 0.5)), "wrong_conf_median": float(np.median(sk[yk == 0]))})
    return recs


def collision_call_times(sim, repeats: int = 300) -> tuple[float, float]:
    """Seconds per collision pass at rest, all collision geoms active: raw ``mj_collision`` vs
    ``SimModel.detect_contacts`` (the same plus its arena-overflow check)."""
    import mujoco

    sim.set_active(None)
    sim.reset()
    t0 = time.perf_counter()
    for _ in range(repeats):
        mujoco.mj_collision(sim.model, sim.data)
    raw = (time.perf_counter() - t0) / repeats
    t0 = time.perf_counter()
    for _ in range(repeats):
        sim.detect_contacts()
    return raw, (time.perf_counter() - t0) / repeats


def oracle_cells(gt, resolution: int):
    """(the GT object with each part as its O-Voxel mask and the GT joints, its ObjectVoxels):
    the form in which predicted parts are judged (cell sweeps)."""
    from funart.baselines.oracle import oracle_prediction
    from funart.eval.convert import gt_object_ovoxel
    from funart.export.voxels import ObjectVoxels
    from funart.ovoxel import transfer_labels

    ov = gt_object_ovoxel(gt, resolution)
    return oracle_prediction(gt, ov, transfer_labels(ov, gt, 2 * ov.voxel_size_m)), ObjectVoxels.from_ovoxel(ov)


def run_library(objects, collision_config, cache, config, prefix: str, fcl_max: int, cells_resolution: int | None = None):
    """GT vs corrupted cases of ``objects``: on CoACD hulls in MuJoCo, or (``cells_resolution``)
    on the cells of each object's GT O-Voxel at that resolution."""
    from funart.export.collision import decompose_scene
    from funart.scene import SceneGraph
    from funart.sim_check.calibration import joint_cases
    from funart.sim_check.parts import MujocoPart
    from funart.sim_check.runner import build_sim, check_joint

    cases, decomp, fcl_rows = [], [], []
    for obj in objects:
        t0 = time.perf_counter()
        if cells_resolution:
            oracle, voxels = oracle_cells(obj, cells_resolution)
            decomp.append(time.perf_counter() - t0)
            cs = joint_cases(oracle, None, config, voxels=voxels)
        else:
            coll = decompose_scene(SceneGraph(obj.name, [obj]), collision_config, cache_dir=cache, progress=False)
            decomp.append(time.perf_counter() - t0)
            cs = joint_cases(obj, coll, config)
        cases.extend(cs)
        low = [f"{c.part}:{c.confidence:.2f}{list(c.flags)}" for c in cs if c.variant == "gt" and c.confidence < 0.5]
        high = [f"{c.part}/{c.variant}:{c.confidence:.2f}" for c in cs if c.variant != "gt" and c.confidence >= 0.5]
        log.info("%s: %d cases, geometry %.1f s; low GT %s; high corrupted %s", obj.name, len(cs), decomp[-1], low, high)
        if len(fcl_rows) < fcl_max and not cells_resolution:
            from dataclasses import replace

            from funart.sim_check.model import SimModel

            sim, _ = build_sim(SceneGraph(obj.name, [obj]), coll, config)
            cfg0 = replace(config.sweep, probe_m=0.0, rest_touch_m=0.0)
            sim0 = SimModel(sim.spec, 0.0)  # collisions only: no distance buffer
            t_raw, t_detect = collision_call_times(sim)
            for part in obj.movable_parts:
                if len(fcl_rows) >= fcl_max:
                    break
                sweep = check_joint(sim, obj, part, config)
                sign = MujocoPart(sim, obj, part, config.sweep).sign
                values = sweep.values
                t_mj, c_mj = mujoco_samples(sim, obj.name, part.name, values, sign, config.sweep)
                t_mj0, c_mj0 = mujoco_samples(sim0, obj.name, part.name, values, sign, cfg0)
                t_fcl, c_fcl = fcl_sweep(obj, coll, part.name, values, with_distance=True)
                t_fcl0, _ = fcl_sweep(obj, coll, part.name, values, with_distance=False)
                fcl_rows.append({"object": obj.name, "part": part.name, "n_samples": int(len(values)), "ngeom": int(sim.model.ngeom),
                                 "mujoco_probe_s": t_mj, "mujoco_collision_s": t_mj0, "fcl_distance_s": t_fcl, "fcl_collision_s": t_fcl0,
                                 "raw_mj_collision_s": t_raw, "detect_contacts_s": t_detect,
                                 "agreement": float(np.mean(c_mj == c_fcl)), "agreement_no_probe": float(np.mean(c_mj0 == c_fcl))})
    return cases, decomp, fcl_rows


def prediction_records(cases, prefix: str) -> list[dict]:
    """TP vs FP separation of the simulation confidence on predicted joints (with its 95 %
    bootstrap interval: the scanned splits have few true positives), false alarms on the true
    positives, sweep time per joint (``funart.train.fusion.prediction_cases``)."""
    from funart.sim_check.confidence import roc_auc, roc_auc_interval

    y = np.array([c.label for c in cases])
    sim = np.array([c.confidence for c in cases])
    pred = np.array([c.predictor for c in cases])
    blocking = {"blocked_near_rest", "blocked_both_directions", "penetrating_at_rest"}
    tp = [c for c in cases if c.label]
    both = len(y) and 0 < y.sum() < len(y)
    recs = [{"name": f"{prefix}tp_fp_auc_sim", "value": roc_auc(sim, y) if both else None, "n": len(cases), "n_tp": int(y.sum()),
             "auc_predictor": roc_auc(pred, y) if both else None,
             "ci95_sim": list(roc_auc_interval(sim, y)) if both else None, "ci95_predictor": list(roc_auc_interval(pred, y)) if both else None},
            {"name": f"{prefix}tp_flagged_blocked_or_penetrating", "value": (sum(1 for c in tp if blocking & set(c.flags)) / len(tp)) if tp else None,
             "n_tp": len(tp), "tp_sim_below_0.5": (sum(1 for c in tp if c.confidence < 0.5) / len(tp)) if tp else None}]
    st = stats(c.seconds for c in cases)
    recs.append({"name": f"{prefix}sweep_joint_s", "value": st["median"], "p90": st["p90"], "n": st["n"]})
    return recs


def run_predictions(objects, resolution: int):
    """The shipped predictor's joints on GT objects (O-Voxel at ``resolution``), swept as
    ``funart run`` sweeps them and labelled by the evaluator (+origin+axis, IoU 0.5)."""
    from funart.pipeline.methods import DecoderMethod
    from funart.train.fusion import prediction_cases

    method = DecoderMethod.load(None, "native", None, "cpu", min_score=0.0)
    cases = []
    for obj in objects:
        t0 = time.perf_counter()
        cs = prediction_cases([obj], method, resolution=resolution)
        cases.extend(cs)
        log.info("%s: %d predicted joints, %d true positives, %.1f s; TP flags %s", obj.name, len(cs), sum(c.label for c in cs),
                 time.perf_counter() - t0, [list(c.flags) for c in cs if c.label])
    return cases


def repair_gain(objects, resolution: int) -> dict:
    """AP50 +origin+axis (standard) and AP50 of the shipped predictor (merged with the rules, min
    score 0) on GT objects at O-Voxel ``resolution``, without and with the simulation-backed
    repair (``funart.pipeline.verification.repair``), scored as ``accuracy.py --repair`` does."""
    from funart.eval.report import evaluate
    from funart.eval.convert import gt_object_ovoxel, object_eval_scene
    from funart.ovoxel import transfer_labels
    from funart.pipeline.methods import DecoderMethod
    from funart.pipeline.predict import predict_ovoxel
    from funart.pipeline.verification import repair

    method = DecoderMethod.load(None, "native", None, "cpu", min_score=0.0)
    before, after, decisions, t_repair = [], [], [], 0.0
    for gt in objects:
        ov = gt_object_ovoxel(gt, resolution)
        labels = transfer_labels(ov, gt, 2 * ov.voxel_size_m)
        prediction = predict_ovoxel(method, ov, gt.name, gt.category, gt.T_world_obj, surface="mesh", gt=gt)
        before.append(object_eval_scene(gt, ov, prediction.obj, labels=labels))
        t0 = time.perf_counter()
        decisions += repair([prediction])
        t_repair += time.perf_counter() - t0
        after.append(object_eval_scene(gt, ov, prediction.obj, labels=labels))

    def ap(scenes) -> tuple[float, float]:
        r = evaluate(scenes, setting="gt-objects").to_dict()
        return r["articulation"]["AP50 +origin+axis (standard)"]["mean"], r["segmentation"]["mean"]["AP50"]

    (oa0, ap0), (oa1, ap1) = ap(before), ap(after)
    return {"ap50_oa_before": oa0, "ap50_oa_after": oa1, "ap50_before": ap0, "ap50_after": ap1, "judged": len(decisions),
            "repaired": sum(d.repaired for d in decisions), "repair_s_per_joint": t_repair / max(len(decisions), 1)}


def split_gt_objects(split_name: str) -> list:
    """The GT objects of a benchmark split (``funart.eval.splits.load_split``)."""
    from funart.eval.splits import load_split

    split = load_split(split_name)
    return [split.materialise_object(item) for item in split.objects]


def run_scanned_predictions(split_name: str, resolution: int, cache: Path, unobserved: bool = True):
    """The shipped predictor's joints on a split's scanned scenes (virtual captures fused as
    ``funart run`` fuses them; maps and O-Voxels cached under ``cache``), swept as ``funart run``
    sweeps them (cells, room box, directions resolved, with ``unobserved`` the space the map
    never observed marked) and labelled by the evaluator on the scene's cells (+origin+axis, IoU 0.5)."""
    from funart.eval.convert import ReconObject, scene_eval_scene
    from funart.eval.metrics import true_positive_predictions
    from funart.eval.splits import load_split
    from funart.pipeline.config import RunConfig
    from funart.pipeline.methods import DecoderMethod
    from funart.pipeline.predict import predict_instances
    from funart.pipeline.reconstruction import fit_room, reconstruct
    from funart.pipeline.verification import unobserved_of, verify, voxels_of
    from funart.scene import SceneGraph
    from funart.sim_check.calibration import Case

    method = DecoderMethod.load(None, "native", None, "cpu", min_score=0.0)
    split = load_split(split_name)
    cfg = RunConfig(device="cpu", resolution=resolution, segmenter="auto", min_frames_seen=3, progress=False)
    cases = []
    for item in split.scenes:
        t0 = time.perf_counter()
        gt_scene = split.materialise_scene(item)
        recon = reconstruct(split.sequence(item, cache / "sequences"), cfg, cache / "stages")
        preds = predict_instances(method, recon.instances, recon.ovoxels)
        movers = [p for p in preds if p.obj.parts]
        if not movers:
            continue
        voxels = voxels_of(movers)
        unknown = unobserved_of(movers, voxels, recon.map.tsdf) if unobserved else None
        found = verify(SceneGraph(item.id, [p.obj for p in movers], room=fit_room(recon.map.tsdf)), voxels=voxels, unknown=unknown)
        recon_objects = [ReconObject(ov, p.obj, inst.gt_name) for inst, ov, p in zip(recon.instances, recon.ovoxels, preds)]
        evaluated = scene_eval_scene(gt_scene, recon_objects, name=item.id, category=split.name)  # after directions were resolved
        tp = true_positive_predictions(evaluated, 0.5, "+origin+axis (standard)")
        sweeps = {f"{js.object}/{js.part}": js for js in found.report.joints}
        n0 = len(cases)
        for k, name in enumerate(evaluated.extras["pred_names"]):
            js = sweeps.get(name)
            if js is None:
                continue
            obj_name, part_name = name.split("/", 1)
            part = next(p.obj for p in movers if p.obj.name == obj_name).part(part_name)
            cases.append(Case(
                object=f"{item.id}/{obj_name}", category=split.name, part=part_name, variant="prediction", label=int(tp[k]),
                confidence=float(js.confidence), free_fraction=js.free_fraction, max_penetration_m=js.max_penetration_m,
                flags=tuple(js.flags), seconds=js.seconds, n_samples=js.n_samples, predictor=float(part.scores.predictor),
                extras={"joint_type": js.joint_type, "unknown_fraction": js.notes.get("unknown_fraction", 0.0),
                        "framed_fraction": js.notes.get("framed_fraction")},
            ))
        new = cases[n0:]
        log.info("%s: %d predicted joints, %d true positives, %.1f s; TP flags %s", item.id, len(new), sum(c.label for c in new),
                 time.perf_counter() - t0, [list(c.flags) for c in new if c.label])
    return cases


def run_scene(seed: int, n_objects: int, collision_config, cache, config) -> dict:
    from funart.export.collision import decompose_scene
    from funart.procgen import generate_scene
    from funart.sim_check.runner import build_sim, check_scene

    from dataclasses import replace

    config = replace(config, include_room=True)
    scene = generate_scene(seed, n_objects=n_objects)
    t0 = time.perf_counter()
    coll = decompose_scene(scene, collision_config, cache_dir=cache, progress=False)
    t_dec = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim, timings = build_sim(scene, coll, config)
    rep = check_scene(scene, coll, config, sim=sim)
    total = time.perf_counter() - t0
    # agreement with the composer's exact-mesh free ranges (ground truth where set)
    diffs, conf = [], []
    for js in rep.joints:
        part = scene.object(js.object).part(js.part)
        conf.append(js.confidence)
        if part.free_range is not None:
            unit = js.reach_m if js.joint_type != "prismatic" else 1.0
            diffs.append(max(abs(js.free_range[0] - part.free_range[0]), abs(js.free_range[1] - part.free_range[1])) * unit)
    return {"n_objects": len(scene.objects), "n_joints": len(rep.joints), "decomposition_s": t_dec, "build_s": timings["build_spec_s"],
            "compile_s": timings["compile_s"], "sweep_s": rep.timings["sweep_s"], "total_s": total, "ngeom": int(sim.model.ngeom),
            "free_range_diff_m": stats(diffs), "free_range_within_1cm": float(np.mean(np.asarray(diffs) <= 0.01)) if diffs else None,
            "confidence": stats(conf)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--smoke", action="store_true", help="one category, one seed, fast CoACD settings, a 2-object scene, no PartNet")
    p.add_argument("--seeds", type=int, nargs="*", default=[0, 1], help="procgen seeds per category (none: skip the procedural library)")
    p.add_argument("--categories", nargs="+", default=None)
    p.add_argument("--partnet", nargs="*", default=["pm-val"], help="PartNet-Mobility object ids, 'pm-val' for the held-out set (default; none: skip)")
    p.add_argument("--collision", choices=("default", "fast"), default=None,
                   help="collision settings: CollisionConfig() or FAST_CONFIG (default: fast with --smoke)")
    p.add_argument("--scenes", type=int, nargs="*", default=[0, 2, 6], help="procgen scene seeds (5 objects each) for the per-scene timing")
    p.add_argument("--scene-objects", type=int, default=5)
    p.add_argument("--engine", choices=("mujoco", "cells"), default="mujoco",
                   help="mujoco: CoACD hulls of the GT meshes; cells: the GT parts as O-Voxel masks at --resolution, swept on their cells")
    p.add_argument("--resolution", type=int, default=64, help="--engine cells: O-Voxel resolution")
    p.add_argument("--predictions", type=int, default=None, metavar="R",
                   help="also the shipped predictor's joints on the --partnet objects at O-Voxel resolution R (min score 0, "
                        "as the accuracy benchmark): TP / FP AUC of the simulation confidence, TPs flagged blocked or penetrating")
    p.add_argument("--repair", type=int, default=None, metavar="R",
                   help="also the simulation-backed repair's AP50 +origin+axis gain on the PartNet-Mobility GT objects at O-Voxel resolution R "
                   "(accuracy.py's pm-val GT setting uses 128)")
    p.add_argument("--prediction-splits", nargs="*", default=[], metavar="SPLIT",
                   help="with --predictions R: also the predictor's joints on these splits (e.g. pm-val funart-synth-val) in "
                        "--prediction-settings (GT objects at R, scans at --scan-resolution), labelled as above")
    p.add_argument("--prediction-settings", nargs="+", default=["gt-objects", "reconstructed"], choices=("gt-objects", "reconstructed"))
    p.add_argument("--scan-cache", type=Path, default=REPO / ".cache" / "scans", help="captures, maps and O-Voxels of the scanned settings")
    p.add_argument("--scan-resolution", type=int, default=64, help="O-Voxel resolution of the scanned settings (funart run's default)")
    p.add_argument("--no-unobserved", action="store_true", help="scanned settings: sweep without the map's unobserved-space grid")
    p.add_argument("--fcl-joints", type=int, default=12, help="joints also swept with FCL")
    p.add_argument("--cache", type=Path, default=REPO / ".cache" / "coacd")
    p.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_sim_check.json")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("funart").setLevel(logging.WARNING)
    sys.path.insert(0, str(REPO))

    from funart.export.collision import FAST_CONFIG, CollisionConfig
    from funart.fsio import atomic_write_text
    from funart.sim_check.runner import CheckConfig

    fast = args.collision == "fast" or (args.collision is None and args.smoke)
    cc = FAST_CONFIG if fast else CollisionConfig()
    config = CheckConfig(include_room=False)
    sha = git_sha()
    t_start = time.perf_counter()

    objects = library_objects(args) if args.seeds else []
    cells = args.resolution if args.engine == "cells" else None
    cases, decomp, fcl_rows = run_library(objects, cc, args.cache, config, "", 2 if args.smoke else args.fcl_joints, cells)
    pm_objects = partnet_objects([] if args.smoke else args.partnet)
    pm_cases, pm_decomp, _ = run_library(pm_objects, cc, args.cache, config, "partnet_", 0, cells) if pm_objects else ([], [], [])
    pred_cases = run_predictions(pm_objects, args.predictions) if args.predictions and pm_objects else []
    gain = repair_gain(pm_objects, args.repair) if args.repair and pm_objects else None
    split_cases = {}  # (split, setting) -> cases
    for split_name in args.prediction_splits if args.predictions else []:
        for setting in args.prediction_settings:
            if setting == "gt-objects" and split_name == "pm-val" and pred_cases and args.partnet == ["pm-val"]:
                split_cases[split_name, setting] = pred_cases  # the same objects, already predicted above
            elif setting == "gt-objects":
                split_cases[split_name, setting] = run_predictions(split_gt_objects(split_name), args.predictions)
            else:
                split_cases[split_name, setting] = run_scanned_predictions(split_name, args.scan_resolution, args.scan_cache, not args.no_unobserved)
    scenes = [run_scene(s, 2 if args.smoke else args.scene_objects, cc, args.cache, config) for s in args.scenes[: 1 if args.smoke else None]]

    params = {"collision": "FAST_CONFIG" if fast else "CollisionConfig()", "probe_m": config.sweep.probe_m,
              "penetration_tol_m": config.sweep.penetration_tol_m, "max_step_m": config.sweep.max_step_m, "device": "cpu",
              "machine": platform.processor() or platform.machine(), "engine": args.engine}
    if cells:
        params.update(collision="none (cells)", resolution=cells)
    records = []

    def rec(name, extra, **kw):
        records.append({"name": name, "params": {**params, **extra}, **kw, "git_sha": sha})

    for r in auc_records(cases, "procgen_"):
        name = r.pop("name")
        value = r.pop("value")
        rec(name, {"objects": len(objects), "categories": len({o.category for o in objects})}, median=value, p90=value, **r)
    for r in auc_records(pm_cases, "partnet_"):
        name = r.pop("name")
        value = r.pop("value")
        rec(name, {"objects": len(pm_objects)}, median=value, p90=value, **r)
    for r in prediction_records(pred_cases, "predicted_") if pred_cases else []:
        name = r.pop("name")
        value = r.pop("value")
        rec(name, {"objects": len(pm_objects), "resolution": args.predictions, "setting": "gt-objects", "min_score": 0.0},
            median=value, p90=r.pop("p90", value), **r)
    if gain is not None:
        rec("repair_ap50_origin_axis_gain", {"objects": len(pm_objects), "resolution": args.repair, "setting": "gt-objects", "min_score": 0.0},
            median=gain["ap50_oa_after"] - gain["ap50_oa_before"], p90=None, **gain)
    for (split_name, setting), cs in split_cases.items():
        tag = f"predicted_{split_name.replace('-', '_')}_{setting.replace('-', '_')}_"
        extra = {"split": split_name, "setting": setting, "resolution": args.predictions if setting == "gt-objects" else args.scan_resolution, "min_score": 0.0,
                 "unobserved_grid": setting == "reconstructed" and not args.no_unobserved}
        for r in prediction_records(cs, tag) if cs else []:
            name = r.pop("name")
            value = r.pop("value")
            rec(name, extra, median=value, p90=r.pop("p90", value), **r)
    gt = [c for c in cases + pm_cases if c.variant == "gt"]
    s = stats(c.seconds for c in gt)
    rec("sweep_joint_s", {"joints": len(gt)}, median=s["median"], p90=s["p90"], mean=s.get("mean"))
    s = stats(c.check_seconds for c in gt)
    rec("check_joint_s", {"joints": len(gt), "note": "sweep + mirror + geometry checks"}, median=s["median"], p90=s["p90"])
    s = stats(c.n_samples for c in gt)
    rec("samples_per_joint", {}, median=s["median"], p90=s["p90"])
    if fcl_rows:
        n = {"joints": len(fcl_rows)}
        for key, note in (("mujoco_probe_s", "mj_kinematics + mj_collision, every pair within the 1 cm probe with its distance"),
                          ("mujoco_collision_s", "the same with probe 0: collisions only"),
                          ("fcl_distance_s", "trimesh/FCL in_collision_other + min_distance_other"),
                          ("fcl_collision_s", "trimesh/FCL in_collision_other only")):
            st = stats(r[key] for r in fcl_rows)
            rec(f"sample_{key}", {**n, "note": note}, median=st["median"], p90=st["p90"])
        for key, note in (("raw_mj_collision_s", "one mj_collision at rest, every collision geom active"),
                          ("detect_contacts_s", "SimModel.detect_contacts: the same plus the arena-overflow check")):
            st = stats(r[key] for r in fcl_rows)
            rec(f"call_{key}", {**n, "note": note}, median=st["median"], p90=st["p90"])
        for num, den in (("fcl_distance_s", "mujoco_probe_s"), ("fcl_collision_s", "mujoco_collision_s"), ("detect_contacts_s", "raw_mj_collision_s")):
            st = stats(r[num] / r[den] for r in fcl_rows)
            rec(f"ratio_{num[:-2]}_over_{den[:-2]}", n, median=st["median"], p90=st["p90"])
        rec("fcl_mujoco_agreement", {**n, "note": "fraction of samples where both say collided / free"},
            median=float(np.median([r["agreement"] for r in fcl_rows])), p90=None,
            mean=float(np.mean([r["agreement"] for r in fcl_rows])))
    s = stats(decomp + pm_decomp)
    rec("geometry_object_s", {"objects": len(objects) + len(pm_objects),
                              "note": "GT O-Voxel + oracle masks" if cells else "CoACD decomposition, cached after the first run"},
        median=s["median"], p90=s["p90"])
    for i, sc in enumerate(scenes):
        rec("scene_check_s", {"scene_seed": args.scenes[i], "n_objects": sc["n_objects"], "n_joints": sc["n_joints"], "ngeom": sc["ngeom"]},
            median=sc["total_s"], p90=sc["total_s"], **{k: sc[k] for k in ("build_s", "compile_s", "sweep_s", "decomposition_s")})
        rec("scene_free_range_vs_composer_m", {"scene_seed": args.scenes[i]}, median=sc["free_range_diff_m"]["median"],
            p90=sc["free_range_diff_m"]["p90"], within_1cm=sc["free_range_within_1cm"])

    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, "".join(json.dumps(r) + "\n" for r in records))
    detail = args.out.with_suffix(".cases.json")
    atomic_write_text(detail, json.dumps({"cases": [c.__dict__ for c in cases + pm_cases + pred_cases + [c for cs in split_cases.values() if cs is not pred_cases for c in cs]], "fcl": fcl_rows, "scenes": scenes}, indent=1, default=str))

    print(f"\nsim_check benchmark ({'smoke' if args.smoke else 'full'}), git {sha}, {time.perf_counter() - t_start:.0f} s total")
    print(f"{'case':38s} {'median':>12s} {'p90':>12s}  notes")
    for r in records:
        med, p90 = r.get("median"), r.get("p90")
        notes = {k: v for k, v in r.items() if k not in ("name", "params", "median", "p90", "git_sha")}
        fmt = (lambda x: "-" if x is None else f"{x:.4g}")
        print(f"{r['name']:38s} {fmt(med):>12s} {fmt(p90):>12s}  {json.dumps(notes)[:110]}")
    print(f"\nwrote {args.out} and {detail}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
