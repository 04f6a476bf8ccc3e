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

Methods: ``funart`` (the part predictor: --weights, --backbone, --preset), ``funart+geometric``
(the predictor's parts merged with the baseline's, ``funart.model.ensemble``: what ``funart
predict`` / ``funart run`` do by default), ``geometric`` (the
training-free baseline, ``funart.baselines``), ``oracle`` (GT as a prediction: 100 on GT objects,
the reconstruction's ceiling otherwise). ``--rescore-sim`` adds the same tables with each part's
score replaced by the fused score after the MuJoCo check (``sim_check.check_scene`` +
``write_back``), to show whether verification improves precision.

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
import subprocess
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from funart.errors import FunArtError, InputError  # noqa: E402
from funart.eval import EvalScene, evaluate, write_report  # noqa: E402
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

log = logging.getLogger("accuracy")
METHODS = ("funart", "funart+geometric", "geometric", "oracle")


# ------------------------------------------------------------------------------------------------
# methods
# ------------------------------------------------------------------------------------------------
class Method:
    """Predicts one object from its O-Voxel. ``T_frame_obj``: predicted object frame -> the
    O-Voxel's metric frame (identity on GT objects; translation(t) for a map instance)."""

    name = "method"

    def predict(self, ov, name: str, category: str, T_world_obj: np.ndarray, T_frame_obj: np.ndarray, gt=None, surface: str = "auto"):
        """surface: "mesh" (GT-mesh O-Voxel) or "fused" (TSDF route), for methods that care."""
        raise NotImplementedError

    def describe(self) -> dict:
        return {"name": self.name}


class GeometricMethod(Method):
    name = "geometric"

    def __init__(self):
        from funart.baselines import GeometricConfig

        self.config = GeometricConfig()

    def predict(self, ov, name, category, T_world_obj, T_frame_obj, gt=None, surface: str = "auto"):
        from dataclasses import replace

        from funart.baselines import predict_geometric

        return predict_geometric(ov, name, category, T_world_obj, T_frame_obj, replace(self.config, surface=surface))

    def describe(self) -> dict:
        from dataclasses import asdict

        return {"name": self.name, "config": asdict(self.config)}


class OracleMethod(Method):
    """GT written as a prediction. ``gt`` = (gt object, its labels on this O-Voxel, T_frame_gtobj)."""

    name = "oracle"

    def predict(self, ov, name, category, T_world_obj, T_frame_obj, gt=None, surface="auto"):
        from funart.baselines import oracle_prediction
        from funart.scene import ArticulatedObject, Scores

        if gt is None:
            return ArticulatedObject(name, category, T_world_obj=T_world_obj, scores=Scores(),
                                     extras={"prediction": {"status": "empty", "reason": "no GT object associated", "method": "oracle"}})
        gt_obj, labels, T_frame_gt = gt
        return oracle_prediction(gt_obj, ov, labels, name=name, T_frame_obj=T_frame_gt, T_world_pred=T_world_obj)


class FunArtMethod(Method):
    """The part predictor on frozen backbone features (``funart.model.pipeline.predict_ovoxel``)."""

    name = "funart"

    def __init__(self, weights: str | None, backbone: str, preset: str | None, device: str, min_score: float, cache_dir: Path | None,
                 merge=None):
        from funart.backbone.features import FeatureExtractor, load_backbone
        from funart.model.inference import InferenceConfig, PartPredictor
        from funart.pipeline import DEFAULT_WEIGHTS

        path = Path(weights) if weights else DEFAULT_WEIGHTS
        if not path.is_file():
            raise InputError(f"predictor weights {path} not found (pass --weights PATH; the shipped CPU weights land at {DEFAULT_WEIGHTS})")
        self.weights, self.backbone_spec, self.min_score, self.merge = str(path), backbone, min_score, merge
        if merge is not None:
            self.name = "funart+geometric"
        self.predictor = PartPredictor.from_weights(path, preset=preset, device=device, config=InferenceConfig(min_score=min_score))
        self.backbone = load_backbone(backbone, device=device)
        self.extractor = FeatureExtractor(self.backbone, cache_dir=cache_dir)

    def predict(self, ov, name, category, T_world_obj, T_frame_obj, gt=None, surface="auto"):
        from funart.geometry import Canonicalization
        from funart.model.pipeline import predict_ovoxel

        t = np.asarray(T_frame_obj)[:3, 3]
        canon = Canonicalization(ov.canonical.centre - t, ov.canonical.scale)  # tau in the predicted object frame
        return predict_ovoxel(self.predictor, self.extractor, ov, name, category, T_world_obj, canon, merge=self.merge, surface=surface).obj

    def describe(self) -> dict:
        from dataclasses import asdict

        return {"name": self.name, "weights": self.weights, "preset": self.predictor.cfg.name, "backbone": self.backbone.describe(),
                "min_score": self.min_score, "merge": None if self.merge is None else asdict(self.merge)}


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


def make_method(args) -> Method:
    if args.method == "geometric":
        return GeometricMethod()
    if args.method == "oracle":
        return OracleMethod()
    if args.method in ("funart", "funart+geometric"):
        from funart.model.ensemble import MergeConfig

        merge = _merge_config(args.merge) if args.method == "funart+geometric" else None
        if args.merge and merge is None:
            raise InputError("--merge applies to --method funart+geometric")
        return FunArtMethod(args.weights, args.backbone, args.preset, args.device, args.min_score, args.cache / "features", merge)
    raise InputError(f"--method {args.method!r}: expected one of {list(METHODS)}")


# ------------------------------------------------------------------------------------------------
# the simulation check on predicted objects (re-scoring)
# ------------------------------------------------------------------------------------------------
def object_voxels(ov, T_frame_obj: np.ndarray):
    """O-Voxel cell centres in the predicted object's frame (for mask-only collision bodies)."""
    from funart.export.voxels import ObjectVoxels
    from funart.geometry import transform_points

    centres = ov.canonical.inverse((ov.coords.astype(np.float64) + 0.5) / ov.resolution - 0.5)
    return ObjectVoxels(transform_points(np.linalg.inv(T_frame_obj), centres), ov.voxel_size_m)


def _fusion(args):
    """The --fusion coefficients, loaded once (main checks the file up front)."""
    from funart.sim_check.confidence import load_fusion

    if not hasattr(args, "_fusion_model"):
        args._fusion_model = load_fusion(args.fusion)
    return args._fusion_model


def sim_rescore(name: str, preds: list, ovoxels: list, T_frames: list, room=None, fusion=None) -> dict:
    """Sweep every predicted joint (direction resolved) and write the fused scores back in place
    (``fusion``: a FusionModel, default the shipped sim_check/fusion.json)."""
    from funart.export.collision import decompose_scene
    from funart.scene import SceneGraph
    from funart.sim_check import CheckConfig, check_scene, write_back

    movers = [(p, ov, T) for p, ov, T in zip(preds, ovoxels, T_frames) if p.parts]
    if not movers:
        return {"joints": 0, "seconds": 0.0}
    t0 = time.perf_counter()
    scene = SceneGraph(name, [p for p, _, _ in movers], room=room)
    collision = decompose_scene(scene, progress=False, voxels={p.name: object_voxels(ov, T) for p, ov, T in movers})
    report = check_scene(scene, collision, CheckConfig(resolve_direction=True))
    write_back(scene, report, fusion)
    return {"joints": len(report.joints), "seconds": time.perf_counter() - t0, "warnings": len(report.warnings)}


# ------------------------------------------------------------------------------------------------
# settings
# ------------------------------------------------------------------------------------------------
@dataclass
class SettingResult:
    setting: str
    scenes: list[EvalScene] = field(default_factory=list)
    scenes_sim: list[EvalScene] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    items: list[dict] = field(default_factory=list)

    def add_time(self, key: str, seconds: float) -> None:
        self.timings[key] = self.timings.get(key, 0.0) + seconds


_GT_CACHE: dict[tuple, tuple] = {}


def run_gt_objects(split: Split, method: Method, args) -> SettingResult:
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
            pred = method.predict(ov, item.id, item.category, gt.T_world_obj, np.eye(4), gt=(gt, labels, np.eye(4)), surface="mesh")
        except FunArtError as exc:
            res.errors.append(f"{item.id}: {method.name}: {exc}")
            continue
        t2 = time.perf_counter()
        res.add_time("predict_s", t2 - t1)
        res.scenes.append(object_eval_scene(gt, ov, pred, category=item.category, labels=labels))
        res.items.append({"id": item.id, "cells": len(ov), "gt_parts": len(res.scenes[-1].gt_instances), "pred_parts": len(pred.parts),
                          "status": pred.extras.get("prediction", {}).get("status"), "predict_s": t2 - t1})
        if args.rescore_sim:
            try:
                info = sim_rescore(item.id, [pred], [ov], [np.eye(4)], fusion=_fusion(args))
                res.add_time("sim_s", info["seconds"])
                res.scenes_sim.append(object_eval_scene(gt, ov, pred, category=item.category, labels=labels, score="fused"))
            except FunArtError as exc:
                res.errors.append(f"{item.id}: simulation check: {exc}")
                res.scenes_sim.append(res.scenes[-1])
        log.info("[%d/%d] %s: %d cells, %d GT / %d predicted parts (%.1f s)", k + 1, len(items), item.id, len(ov),
                 len(res.scenes[-1].gt_instances), len(pred.parts), time.perf_counter() - t0)
    return res


def _recon_objects(seq_dir: Path, args, segmenter: str):
    """Map + extracted instances + O-Voxels, through ``funart run``'s own (cached) stages."""
    from funart.pipeline import RunConfig, _key, fit_room, sequence_fingerprint, stage_map, stage_objects

    cfg = RunConfig(device=args.device, resolution=args.resolution, segmenter=segmenter, min_frames_seen=args.min_frames, progress=False)
    (args.cache / "stages").mkdir(parents=True, exist_ok=True)
    tsdf, _seq, seg_name, _cached = stage_map(seq_dir, cfg, args.cache / "stages")
    map_key = _key(sequence_fingerprint(seq_dir), cfg.voxel_size_m, seg_name)
    objects, ovoxels, dropped = stage_objects(tsdf, cfg, args.cache / "stages", map_key)
    return objects, ovoxels, dropped, fit_room(tsdf), seg_name


def run_reconstructed(split: Split, method: Method, args) -> SettingResult:
    from funart.model.pipeline import world_aligned_frame

    res = SettingResult("reconstructed")
    items = split.scenes[: args.limit] if args.limit else split.scenes
    for k, item in enumerate(items):
        t0 = time.perf_counter()
        try:
            gt_scene = split.materialise_scene(item)
            seq = split.sequence(item, args.cache / "sequences")
            t1 = time.perf_counter()
            objects, ovoxels, dropped, room, seg_name = _recon_objects(seq, args, "geometric" if item.source == "articulate3d" else "auto")
        except FunArtError as exc:
            res.errors.append(f"{item.id}: reconstruction: {exc}")
            continue
        t2 = time.perf_counter()
        res.add_time("capture_s", t1 - t0)
        res.add_time("reconstruct_s", t2 - t1)
        if dropped:
            res.notes.append(f"{item.id}: map instances {dropped} dropped (seen in < {args.min_frames} frames)")
        # oracle: each instance's GT object by majority of its labelled cells
        gt_for = [None] * len(ovoxels)
        if isinstance(method, OracleMethod) and gt_scene is not None:
            from funart.ovoxel import transfer_labels

            _, _, obj_index, _ = scene_labels(gt_scene, ovoxels, 0.03)
            offsets = np.cumsum([0] + [len(ov) for ov in ovoxels])
            for i, ov in enumerate(ovoxels):
                oi = obj_index[offsets[i] : offsets[i + 1]]
                if (oi >= 0).any():
                    g = gt_scene.objects[int(np.bincount(oi[oi >= 0]).argmax())]
                    gt_for[i] = (g, transfer_labels(ov, g, max(0.03, 2 * ov.voxel_size_m), T_frame_obj=g.T_world_obj), g.T_world_obj)
        preds, frames = [], []
        for i, (obj, ov) in enumerate(zip(objects, ovoxels)):
            T = world_aligned_frame(obj.points_world)
            try:
                pred = method.predict(ov, f"obj{i}", "object", T, T, gt=gt_for[i], surface="fused")
            except FunArtError as exc:
                res.errors.append(f"{item.id}/obj{i}: {method.name}: {exc}")
                from funart.scene import ArticulatedObject, Scores

                pred = ArticulatedObject(f"obj{i}", "object", T_world_obj=T, scores=Scores())
            pred.extras["gt_name"] = obj.gt_name
            preds.append(pred)
            frames.append(T)
        t3 = time.perf_counter()
        res.add_time("predict_s", t3 - t2)
        recon = [ReconObject(ov, p, o.gt_name) for o, ov, p in zip(objects, ovoxels, preds)]
        res.scenes.append(_score_scene(split, item, gt_scene, recon, "predictor"))
        ev = res.scenes[-1]
        res.items.append({"id": item.id, "instances": len(objects), "cells": ev.num_points, "gt_parts": len(ev.gt_instances),
                          "pred_parts": sum(len(p.parts) for p in preds), "unobserved_gt": ev.extras.get("unobserved_gt", []),
                          "missed_objects": ev.extras.get("missed_objects", []), "association": ev.extras.get("association", []),
                          "segmenter": seg_name})
        if args.rescore_sim:
            try:
                info = sim_rescore(item.id, preds, ovoxels, frames, room, fusion=_fusion(args))
                res.add_time("sim_s", info["seconds"])
                res.scenes_sim.append(_score_scene(split, item, gt_scene, recon, "fused"))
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
def _git(*cmd: str) -> str:
    try:
        return subprocess.run(["git", *cmd], cwd=REPO, capture_output=True, text=True, check=True).stdout.strip()
    except Exception:
        return "unknown"


def meta(args, split: Split, method: Method) -> dict:
    dirty = _git("status", "--porcelain", "--untracked-files=no")
    return {
        "command": " ".join(shlex.quote(a) for a in [Path(sys.argv[0]).name if sys.argv else "accuracy.py", *args.argv]),
        "git_commit": _git("rev-parse", "HEAD"),
        "git_dirty": bool(dirty) if dirty != "unknown" else None,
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
    ap.add_argument("--split", required=True, help="funart-synth-val | funart-synth-test | pm-val | pm-dev | a split .json | articulate3d:<root>")
    ap.add_argument("--setting", default="both", choices=[*SETTINGS, "both"])
    ap.add_argument("--method", default="funart", choices=METHODS)
    ap.add_argument("--merge", action="append", default=[], metavar="FIELD=VALUE",
                    help="funart+geometric: override a funart.model.ensemble.MergeConfig field (repeatable)")
    ap.add_argument("--weights", default=None, help="predictor weights (.safetensors; default assets/predictor/cpu.safetensors)")
    ap.add_argument("--backbone", default="native", help="native (assets/native_scvae) or a folder of SC-VAE checkpoints")
    ap.add_argument("--preset", default=None, help="predictor preset the weights must have (default: what they declare)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--resolution", type=int, default=64, help="O-Voxel resolution R (default 64)")
    ap.add_argument("--min-score", type=float, default=0.0, help="predictor queries below this score are dropped (default 0: ranking only)")
    ap.add_argument("--min-frames", type=int, default=3, help="reconstructed: instances seen in fewer frames are dropped")
    ap.add_argument("--rescore-sim", action="store_true", help="also score with the fused score after the MuJoCo check")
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
        for suffix, scenes in (("", res.scenes), ("_sim", res.scenes_sim if args.rescore_sim else [])):
            if not scenes:
                continue
            label = setting + (" (fused score after the simulation check)" if suffix else "")
            report = evaluate(scenes, setting=label)
            title = f"{method.name} on {split.label}"
            write_report(report, args.out / f"{setting}{suffix}", title=title)
            entry["report" + suffix] = report.to_dict()
            text = report.markdown(title)
            md += [text, motion_line(report), ""]
            print(text)
            print(motion_line(report))
            print()
        if res.errors:
            md += ["Errors:", *[f"- {e}" for e in res.errors], ""]
            print(f"{len(res.errors)} errors in {setting}:", *res.errors[:10], sep="\n  ")
        out["settings"][setting] = entry
    atomic_write_text(args.out / "accuracy.json", json.dumps(out, indent=1, default=_json_default).replace("NaN", "null"))
    atomic_write_text(args.out / "accuracy.md", "\n".join(md) + "\n")
    print(f"wrote {args.out / 'accuracy.json'} and {args.out / 'accuracy.md'}")
    return 0


def _json_default(v):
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
