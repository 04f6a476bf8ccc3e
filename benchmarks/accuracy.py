"""Accuracy of a method on a benchmark split: the seed's three tables for both input settings.

    .venv/bin/python benchmarks/accuracy.py --split funart-synth-val --method geometric
    .venv/bin/python benchmarks/accuracy.py --split funart-synth-val --method funart \\
        --weights assets/predictor/cpu.safetensors --backbone native --rescore-sim
    .venv/bin/python benchmarks/accuracy.py --split pm-dev --setting gt-objects --method geometric
    .venv/bin/python benchmarks/accuracy.py --split articulate3d:/data/articulate3d --method funart
    .venv/bin/python benchmarks/accuracy.py --split funart-synth-val --smoke --method oracle

Settings (``funart.eval.convert``):
- ``gt-objects``: each GT object's rest mesh -> O-Voxel at --resolution (object frame); the
  method predicts on that O-Voxel; scored on its cells (GT labels by ``transfer_labels``).
- ``reconstructed``: each scene is generated, captured virtually (``funart.capture``, cached
  under --cache), fused into an instance TSDF (the capture's 2D instance masks: the GT-mask
  segmenter, as ``funart run`` does when masks exist) and every extracted instance converted to
  an O-Voxel (the direct TSDF route, world frame); the method predicts per instance; scored on
  the concatenated cells with GT labels from the placed GT meshes. For ``articulate3d:<root>``
  splits the scan's own posed RGB-D sequence is reconstructed (geometric segmenter) and the
  predictions are lifted onto the scan's evaluation points (``points_eval_scene``).

Methods (``funart.pipeline.methods``; every prediction goes through ``funart.pipeline.predict``
as in ``funart predict`` / ``funart run``): ``funart`` (the part predictor: --weights, --backbone,
--preset), ``funart+geometric`` (the predictor's parts merged with the baseline's,
``funart.model.ensemble``: what ``funart predict`` / ``funart run`` do by default), ``geometric``
(the training-free baseline, ``funart.baselines``), ``oracle`` (GT as a prediction: 100 on GT
objects, the reconstruction's ceiling otherwise). ``--rescore-sim`` adds the same tables with each
part's score replaced by the fused score after ``funart.pipeline.verify`` (the MuJoCo check with
directions resolved, written back), to show whether verification improves precision.
``--repair`` adds the same tables after the simulation-backed joint repair
(``funart.pipeline.verification.repair``: the predicted joints replaced where a competing
hypothesis wins on the fused score; the scores ranking them stay the predictor's), so one run
shows the repair's gain; with both flags the ``_sim`` tables score the repaired joints.

Output (--out, default benchmarks/results/accuracy/<split>_<method>): ``accuracy.json`` (meta:
command, git commit, machine, date, split fingerprint; per setting the report, notes, timings),
``accuracy.md`` (the same tables), and ``<setting>[_sim].json/.md`` from ``funart.eval.write_report``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import platform
import shlex
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from funart.cli_options import add_predictor_options  # noqa: E402
from funart.errors import FunArtError, InputError  # noqa: E402
from funart.eval import EvalScene, evaluate, write_report  # noqa: E402
from funart.eval.anatomy import anatomy_table  # noqa: E402
from funart.eval.convert import (  # noqa: E402
    DEFAULT_LABEL_DISTANCE_VOXELS,
    ReconObject,
    gt_object_ovoxel,
    object_eval_scene,
    points_eval_scene,
    scene_eval_scene,
    scene_labels,
)
from funart.eval.splits import SETTINGS, Split, load_split  # noqa: E402
from funart.fsio import atomic_write_text  # noqa: E402
from funart.pipeline.predict import predict_instances, predict_ovoxel  # noqa: E402
from funart.provenance import git_dirty, git_sha  # noqa: E402
from funart.pipeline.reconstruction import fit_room  # noqa: E402

log = logging.getLogger("accuracy")
METHODS = ("funart", "funart+geometric", "geometric", "oracle")


# ------------------------------------------------------------------------------------------------
# methods (funart.pipeline.methods, plus the oracle that only a benchmark has)
# ------------------------------------------------------------------------------------------------
class OracleMethod:
    """GT written as a prediction. ``gt`` = (gt object, its labels on this O-Voxel, T_frame_gtobj:
    GT object frame -> the O-Voxel's metric frame, the predicted object's)."""

    name = "oracle"

    def predict(self, ov, name, category, T_world_obj, surface="auto", gt=None):
        from funart.baselines import oracle_prediction
        from funart.scene import ArticulatedObject, Scores

        if gt is None:
            return ArticulatedObject(name, category, T_world_obj=T_world_obj, scores=Scores(),
                                     extras={"prediction": {"status": "empty", "reason": "no GT object associated", "method": "oracle"}})
        gt_obj, labels, T_frame_gt = gt
        return oracle_prediction(gt_obj, ov, labels, name=name, T_frame_obj=T_frame_gt, T_world_pred=T_world_obj)

    def describe(self) -> dict:
        return {"name": self.name}


def _merge_config(items: list[str]):
    """MergeConfig with FIELD=VALUE overrides (numbers)."""
    from dataclasses import fields

    from funart.model.ensemble import MergeConfig

    names = {f.name for f in fields(MergeConfig)}
    kw = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in names:
            raise InputError(f"--merge {item!r}: expected FIELD=VALUE with FIELD one of {sorted(names)}")
        try:
            kw[key] = float(value)
        except ValueError:
            raise InputError(f"--merge {item!r}: {value!r} is not a number") from None
    return MergeConfig(**kw)


def make_method(args):
    from funart.pipeline.methods import DecoderMethod, RulesMethod

    if args.method == "geometric":
        return RulesMethod()
    if args.method == "oracle":
        return OracleMethod()
    if args.method in ("funart", "funart+geometric"):
        if args.merge and args.method != "funart+geometric":
            raise InputError("--merge applies to --method funart+geometric")
        return DecoderMethod.load(args.weights, args.backbone, args.preset, args.device, args.min_score,
                                  decoder_only=args.method == "funart", merge=_merge_config(args.merge), cache_dir=args.cache / "features")
    raise InputError(f"--method {args.method!r}: expected one of {list(METHODS)}")


# ------------------------------------------------------------------------------------------------
# the simulation check on predicted objects (re-scoring)
# ------------------------------------------------------------------------------------------------
def _fusion(args):
    """The --fusion coefficients, loaded once (main checks the file up front)."""
    from funart.sim_check.confidence import load_fusion

    if not hasattr(args, "_fusion_model"):
        args._fusion_model = load_fusion(args.fusion)
    return args._fusion_model


def repair_joints(res: "SettingResult", item_id: str, preds: list, room=None, tsdf=None) -> None:
    """``funart.pipeline.verification.repair`` on the predicted objects in place (the joints
    ``funart predict`` / ``funart run`` would keep with repair on; ``tsdf``: a scan's map, as
    ``funart run`` passes it), counted into ``res``."""
    from funart.pipeline.verification import repair

    t0 = time.perf_counter()
    try:
        decisions = repair(preds, room, tsdf=tsdf)
    except FunArtError as exc:
        res.errors.append(f"{item_id}: repair: {exc}")
        return
    res.add_time("repair_s", time.perf_counter() - t0)
    res.repair["judged"] = res.repair.get("judged", 0) + len(decisions)
    res.repair["repaired"] = res.repair.get("repaired", 0) + sum(d.repaired for d in decisions)
    for d in decisions:
        if d.repaired:
            res.repair.setdefault("changes", []).append(f"{item_id}/{d.object}/{d.part}: {d.why}")


def repair_tally(res: "SettingResult", before: EvalScene, after: EvalScene, objects: list) -> None:
    """Count into ``res.repair`` the joints the repair made true positives (+origin+axis
    standard, IoU 0.5) and those it made false positives (with their predictor scores), and of
    the true positives before the repair, how many had an alternative that the simulation
    scored at least as high as the right joint (``objects``: the predicted objects, repaired)."""
    from funart.eval.metrics import true_positive_predictions
    from funart.sim_check.repair import RepairConfig

    crit = "+origin+axis (standard)"
    tp0, tp1 = true_positive_predictions(before, 0.5, crit), true_positive_predictions(after, 0.5, crit)
    for key, rows in (("fixed", np.flatnonzero(~tp0 & tp1)), ("broken", np.flatnonzero(tp0 & ~tp1))):
        res.repair[key] = res.repair.get(key, 0) + len(rows)
        res.repair.setdefault(f"{key}_scores", []).extend(round(float(before.pred_scores[k]), 3) for k in rows)
    by_name = {o.name: o for o in objects}
    for k in np.flatnonzero(tp0):
        obj_name, _, part_name = before.extras["pred_names"][k].partition("/")
        record = by_name[obj_name].part(part_name).extras.get("repair") if obj_name in by_name else None
        if record is None:
            continue
        right = record["hypotheses"][0]["confidence"]
        alternatives = [h["confidence"] for h in record["hypotheses"][1:] if h["confidence"] is not None]
        res.repair["tp_judged"] = res.repair.get("tp_judged", 0) + 1
        if right is not None and alternatives and max(alternatives) >= right:
            res.repair["tp_alternative_as_high"] = res.repair.get("tp_alternative_as_high", 0) + 1
        if right is not None and right < RepairConfig().wrong_below:  # the repair would look for an alternative
            res.repair["tp_judged_wrong"] = res.repair.get("tp_judged_wrong", 0) + 1


def sim_rescore(name: str, preds: list, room=None, fusion=None, tsdf=None) -> dict:
    """``funart.pipeline.verify`` on the predicted objects (``ObjectPrediction``s; mask-only parts
    from their O-Voxels, directions resolved; ``tsdf``: the scan's map, whose unobserved space the
    sweeps are told of, as in ``funart run``): the fused scores are written back in place
    (``fusion``: a FusionModel, default the shipped sim_check/fusion.json)."""
    from funart.pipeline.verification import unobserved_of, verify, voxels_of
    from funart.scene import SceneGraph

    movers = [p for p in preds if p.obj.parts]
    if not movers:
        return {"joints": 0, "seconds": 0.0}
    t0 = time.perf_counter()
    scene = SceneGraph(name, [p.obj for p in movers], room=room)
    voxels = voxels_of(movers)
    found = verify(scene, voxels=voxels, unknown=None if tsdf is None else unobserved_of(movers, voxels, tsdf), fusion=fusion)
    return {"joints": len(found.report.joints), "seconds": time.perf_counter() - t0, "warnings": len(found.report.warnings)}


# ------------------------------------------------------------------------------------------------
# settings
# ------------------------------------------------------------------------------------------------
@dataclass
class SettingResult:
    setting: str
    scenes: list[EvalScene] = field(default_factory=list)
    scenes_sim: list[EvalScene] = field(default_factory=list)
    scenes_repair: list[EvalScene] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    items: list[dict] = field(default_factory=list)
    repair: dict = field(default_factory=dict)

    def add_time(self, key: str, seconds: float) -> None:
        self.timings[key] = self.timings.get(key, 0.0) + seconds


_GT_CACHE: dict[tuple, tuple] = {}


def run_gt_objects(split: Split, method, args) -> SettingResult:
    from funart.ovoxel import transfer_labels

    res = SettingResult("gt-objects")
    items = split.objects[: args.limit] if args.limit else split.objects
    for k, item in enumerate(items):
        t0 = time.perf_counter()
        key = (split.fingerprint, item.id, args.resolution)
        try:
            if key not in _GT_CACHE:  # several methods scored in one process share the ground truth
                gt = split.materialise_object(item)
                ov = gt_object_ovoxel(gt, args.resolution)
                _GT_CACHE[key] = (gt, ov, transfer_labels(ov, gt, DEFAULT_LABEL_DISTANCE_VOXELS * ov.voxel_size_m))
            gt, ov, labels = _GT_CACHE[key]
        except FunArtError as exc:
            res.errors.append(f"{item.id}: ground truth: {exc}")
            continue
        t1 = time.perf_counter()
        res.add_time("ground_truth_s", t1 - t0)
        try:
            prediction = predict_ovoxel(method, ov, item.id, item.category, gt.T_world_obj, surface="mesh", gt=(gt, labels, np.eye(4)))
            pred = prediction.obj
        except FunArtError as exc:
            res.errors.append(f"{item.id}: {method.name}: {exc}")
            continue
        t2 = time.perf_counter()
        res.add_time("predict_s", t2 - t1)
        res.scenes.append(object_eval_scene(gt, ov, pred, category=item.category, labels=labels))
        res.items.append({"id": item.id, "cells": len(ov), "gt_parts": len(res.scenes[-1].gt_instances), "pred_parts": len(pred.parts),
                          "status": pred.extras.get("prediction", {}).get("status"), "predict_s": t2 - t1})
        if args.repair:
            repair_joints(res, item.id, [prediction])
            res.scenes_repair.append(object_eval_scene(gt, ov, pred, category=item.category, labels=labels))
            repair_tally(res, res.scenes[-1], res.scenes_repair[-1], [pred])
        if args.rescore_sim:
            try:
                info = sim_rescore(item.id, [prediction], fusion=_fusion(args))
                res.add_time("sim_s", info["seconds"])
                res.scenes_sim.append(object_eval_scene(gt, ov, pred, category=item.category, labels=labels, score="fused"))
            except FunArtError as exc:
                res.errors.append(f"{item.id}: simulation check: {exc}")
                res.scenes_sim.append(res.scenes[-1])
        log.info("[%d/%d] %s: %d cells, %d GT / %d predicted parts (%.1f s)", k + 1, len(items), item.id, len(ov),
                 len(res.scenes[-1].gt_instances), len(pred.parts), time.perf_counter() - t0)
    return res


def _reconstruct(seq_dir: Path, args, segmenter: str):
    """Map + extracted instances + O-Voxels through ``funart run``'s own (cached) stages."""
    from funart.pipeline.config import RunConfig
    from funart.pipeline.reconstruction import reconstruct

    cfg = RunConfig(device=args.device, resolution=args.resolution, segmenter=segmenter, min_frames_seen=args.min_frames, progress=False)
    return reconstruct(seq_dir, cfg, args.cache / "stages")


def _oracle_gt(gt_scene, recon) -> list:
    """Per instance (GT object by majority of its labelled cells, its labels on the O-Voxel,
    GT object frame -> predicted object frame), or None."""
    from funart.ovoxel import transfer_labels
    from funart.pipeline.predict import world_aligned_frame

    ovoxels = recon.ovoxels
    gt_for = [None] * len(ovoxels)
    _, _, obj_index, _ = scene_labels(gt_scene, ovoxels, 0.03)
    offsets = np.cumsum([0] + [len(ov) for ov in ovoxels])
    for i, (inst, ov) in enumerate(zip(recon.instances, ovoxels)):
        oi = obj_index[offsets[i] : offsets[i + 1]]
        if (oi >= 0).any():
            g = gt_scene.objects[int(np.bincount(oi[oi >= 0]).argmax())]
            labels = transfer_labels(ov, g, max(0.03, 2 * ov.voxel_size_m), T_frame_obj=g.T_world_obj)
            gt_for[i] = (g, labels, np.linalg.inv(world_aligned_frame(inst.points_world)) @ g.T_world_obj)
    return gt_for


def run_reconstructed(split: Split, method, args) -> SettingResult:
    res = SettingResult("reconstructed")
    items = split.scenes[: args.limit] if args.limit else split.scenes
    for k, item in enumerate(items):
        t0 = time.perf_counter()
        try:
            gt_scene = split.materialise_scene(item)
            seq = split.sequence(item, args.cache / "sequences")
            t1 = time.perf_counter()
            recon = _reconstruct(seq, args, "geometric" if item.source == "articulate3d" else "auto")
        except FunArtError as exc:
            res.errors.append(f"{item.id}: reconstruction: {exc}")
            continue
        t2 = time.perf_counter()
        res.add_time("capture_s", t1 - t0)
        res.add_time("reconstruct_s", t2 - t1)
        objects, ovoxels = recon.instances, recon.ovoxels
        if recon.dropped:
            res.notes.append(f"{item.id}: map instances {recon.dropped} dropped (seen in < {args.min_frames} frames)")
        gt_for = _oracle_gt(gt_scene, recon) if isinstance(method, OracleMethod) and gt_scene is not None else None
        errors: list[str] = []
        predictions = predict_instances(method, objects, ovoxels, gt=gt_for, errors=errors)
        res.errors.extend(f"{item.id}/{e}" for e in errors)
        preds = [p.obj for p in predictions]
        for p, obj in zip(preds, objects):
            p.extras["gt_name"] = obj.gt_name
        t3 = time.perf_counter()
        res.add_time("predict_s", t3 - t2)
        recon_objects = [ReconObject(ov, p, o.gt_name) for o, ov, p in zip(objects, ovoxels, preds)]
        res.scenes.append(_score_scene(split, item, gt_scene, recon_objects, "predictor"))
        ev = res.scenes[-1]
        res.items.append({"id": item.id, "instances": len(objects), "cells": ev.num_points, "gt_parts": len(ev.gt_instances),
                          "pred_parts": sum(len(p.parts) for p in preds), "unobserved_gt": ev.extras.get("unobserved_gt", []),
                          "missed_objects": ev.extras.get("missed_objects", []), "association": ev.extras.get("association", []),
                          "segmenter": recon.map.segmenter})
        room = fit_room(recon.map.tsdf) if args.repair or args.rescore_sim else None
        if args.repair:
            repair_joints(res, item.id, predictions, room, recon.map.tsdf)
            res.scenes_repair.append(_score_scene(split, item, gt_scene, recon_objects, "predictor"))
            repair_tally(res, ev, res.scenes_repair[-1], preds)
        if args.rescore_sim:
            try:
                info = sim_rescore(item.id, predictions, room, fusion=_fusion(args), tsdf=recon.map.tsdf)
                res.add_time("sim_s", info["seconds"])
                res.scenes_sim.append(_score_scene(split, item, gt_scene, recon_objects, "fused"))
            except FunArtError as exc:
                res.errors.append(f"{item.id}: simulation check: {exc}")
                res.scenes_sim.append(ev)
        log.info("[%d/%d] %s: %d instances, %d GT parts observed (%.1f s)", k + 1, len(items), item.id, len(objects), len(ev.gt_instances),
                 time.perf_counter() - t0)
    return res


def _score_scene(split: Split, item, gt_scene, recon: list, score: str) -> EvalScene:
    if item.source == "articulate3d":
        from funart.datasets.articulate3d import read_articulate3d_scene

        return points_eval_scene(read_articulate3d_scene(item.path), recon, score=score)
    return scene_eval_scene(gt_scene, recon, name=item.id, category=split.name, score=score)


# ------------------------------------------------------------------------------------------------
# output
# ------------------------------------------------------------------------------------------------
def meta(args, split: Split, method) -> dict:
    return {
        "command": " ".join(shlex.quote(a) for a in [Path(sys.argv[0]).name if sys.argv else "accuracy.py", *args.argv]),
        "git_commit": git_sha(short=False),
        "git_dirty": git_dirty(),
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": {"node": platform.node(), "platform": platform.platform(), "python": platform.python_version(),
                    "cpus": os.cpu_count(), "processor": platform.processor() or platform.machine()},
        "split": split.describe(),
        "method": method.describe(),
        "resolution": args.resolution,
    }


def motion_line(report) -> str:
    m = report.motion_range
    rot, trans = m.median_error.get("rotation_deg"), m.median_error.get("translation_m")
    fmt = lambda v, d: "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{d}f}"  # noqa: E731
    return (f"motion range: {m.num_gt} GT spans, {m.num_matched} matched, {m.num_correct} correct; all-part recall "
            f"{fmt(100 * m.all_part_recall, 1)}, matched accuracy {fmt(100 * m.matched_accuracy, 1)}; median error "
            f"{fmt(rot, 1)} deg (rotation), {fmt(trans, 3)} m (translation)")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--split", required=True, help="funart-synth-val | funart-synth-test | pm-val | pm-extra-val | pm-dev | a split .json (e.g. a pm-user file) | articulate3d:<root>")
    ap.add_argument("--setting", default="both", choices=[*SETTINGS, "both"])
    ap.add_argument("--method", default="funart", choices=METHODS)
    ap.add_argument("--merge", action="append", default=[], metavar="FIELD=VALUE",
                    help="funart+geometric: override a funart.model.ensemble.MergeConfig field (repeatable)")
    add_predictor_options(ap, device="cpu", min_score=0.0, min_score_help="0 here: the protocol ranks every query")
    ap.add_argument("--min-frames", type=int, default=3, help="reconstructed: instances seen in fewer frames are dropped")
    ap.add_argument("--rescore-sim", action="store_true", help="also score with the fused score after the MuJoCo check")
    ap.add_argument("--repair", action="store_true",
                    help="also score the joints after the simulation-backed repair (funart.sim_check.repair; before --rescore-sim)")
    ap.add_argument("--fusion", type=Path, default=None, help="--rescore-sim: fusion coefficients JSON (default: the shipped sim_check/fusion.json)")
    ap.add_argument("--smoke", action="store_true", help="the split's small smoke subset")
    ap.add_argument("--limit", type=int, default=None, help="at most this many items per setting")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--cache", type=Path, default=None, help="captures / maps / features cache (default <out>/cache)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    args.argv = argv
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, format="%(message)s")
    if args.fusion is not None and not args.rescore_sim:
        raise InputError("--fusion applies to the --rescore-sim tables: pass --rescore-sim too")
    if args.rescore_sim:
        _fusion(args)  # a bad --fusion file fails here, not once per scene
    split = load_split(args.split, smoke=args.smoke)
    safe = split.name.replace(":", "_").replace("/", "_").strip("_")
    args.out = args.out or REPO / "benchmarks" / "results" / "accuracy" / f"{safe}_{args.method}{'_smoke' if args.smoke else ''}"
    args.cache = args.cache or args.out / "cache"
    method = make_method(args)
    settings = list(SETTINGS) if args.setting == "both" else [args.setting]
    if not split.objects and "gt-objects" in settings:
        settings.remove("gt-objects")
        log.warning("split %s has no GT objects: skipping the gt-objects setting", split.name)
    info = meta(args, split, method)
    out: dict = {"schema": "funart.accuracy", "version": 1, "meta": info, "settings": {}}
    md = [f"# Accuracy: {method.name} on {split.label}", "",
          f"`{info['command']}`  ", f"commit {info['git_commit']}{' (dirty)' if info['git_dirty'] else ''}, {info['date_utc']}, "
          f"{info['machine']['node']} ({info['machine']['platform']}, {info['machine']['cpus']} CPUs)", ""]
    for setting in settings:
        t0 = time.perf_counter()
        res = run_gt_objects(split, method, args) if setting == "gt-objects" else run_reconstructed(split, method, args)
        res.timings["total_s"] = time.perf_counter() - t0
        entry: dict = {"num_items": len(res.scenes), "notes": res.notes, "errors": res.errors, "timings": res.timings, "items": res.items}
        if args.repair:
            entry["repair"] = res.repair
            line = (f"repair: {res.repair.get('repaired', 0)} of {res.repair.get('judged', 0)} predicted joints repaired; "
                    f"{res.repair.get('fixed', 0)} became true positives (+origin+axis, IoU 0.5), {res.repair.get('broken', 0)} stopped being ones; "
                    f"{res.repair.get('tp_alternative_as_high', 0)} of {res.repair.get('tp_judged', 0)} true positives had an alternative "
                    f"the simulation scored as high, {res.repair.get('tp_judged_wrong', 0)} the simulation judged wrong")
            md += [line, ""]
            print(line)
        labels = {"": "", "_repair": " (joints after the simulation-backed repair)", "_sim": " (fused score after the simulation check)"}
        for suffix, scenes in (("", res.scenes), ("_repair", res.scenes_repair), ("_sim", res.scenes_sim if args.rescore_sim else [])):
            if not scenes:
                continue
            label = setting + labels[suffix]
            report = evaluate(scenes, setting=label)
            title = f"{method.name} on {split.label}"
            write_report(report, args.out / f"{setting}{suffix}", title=title)
            entry["report" + suffix] = report.to_dict()
            text = report.markdown(title)
            anatomy = anatomy_table(scenes)  # funart.eval.anatomy: where the parts and FIEs are lost, per category
            entry["anatomy" + suffix] = anatomy.to_dict()
            md += [text, motion_line(report), "", anatomy.markdown(f"{title}, {label}"), ""]
            print(text, motion_line(report), "", anatomy.markdown(f"{title}, {label}"), "", sep="\n")
        if res.errors:
            md += ["Errors:", *[f"- {e}" for e in res.errors], ""]
            print(f"{len(res.errors)} errors in {setting}:", *res.errors[:10], sep="\n  ")
        out["settings"][setting] = entry
    atomic_write_text(args.out / "accuracy.json", json.dumps(out, indent=1, default=json_default).replace("NaN", "null"))
    atomic_write_text(args.out / "accuracy.md", "\n".join(md) + "\n")
    print(f"wrote {args.out / 'accuracy.json'} and {args.out / 'accuracy.md'}")
    return 0


def json_default(v):
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    return str(v)


if __name__ == "__main__":
    raise SystemExit(main())
