"""``funart train eval`` and ``funart train coverage``: the predictor on the recipe's validation
splits (GT-object setting of ``funart.eval``, through ``funart.pipeline``), and the FIE token
coverage of the token selection."""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from funart.errors import ConfigError

log = logging.getLogger(__name__)


def json_default(o):
    """numpy / Path values in JSON dumps."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def _report_dict(rep) -> dict:
    return rep.to_dict() if hasattr(rep, "to_dict") else asdict(rep)


def headline(rep: dict) -> dict:
    """The numbers the model card quotes."""
    a = rep["articulation"]
    return {"AP50": a["AP50"]["mean"], "AP50 +axis": a["AP50 +axis"]["mean"], "AP50 +origin": a["AP50 +origin"]["mean"],
            "AP": rep["segmentation"]["mean"]["AP"],
            "interactable AP50": (rep.get("interactable") or {}).get("mean", {}).get("AP50"),
            "motion_range": rep["motion_range"]}


def object_headline(rep: dict) -> dict:
    """The part of ``headline`` kept per object (what ``objects_right`` counts)."""
    head = headline(rep)
    return {k: head[k] for k in ("AP50", "AP50 +axis", "interactable AP50")}


def objects_right(per_object: dict[str, dict]) -> dict:
    """How many objects the predictor gets right by the protocol, one object at a time: every GT
    movable part found at IoU >= 0.5 with no better-ranked false positive (AP50 = 1), also with the
    axis (AP50 +axis = 1), and with its interactables (interactable AP50 = 1, objects with
    interactables only). Objects without movable GT (AP50 None) are not counted."""
    def one(x) -> bool:  # AP of a perfect ranking is 1 up to float rounding (0.9999999999999999 for 3 parts)
        return x is not None and math.isclose(x, 1.0, abs_tol=1e-9)

    scored = {k: v for k, v in per_object.items() if v["AP50"] is not None}
    with_fies = [v for v in scored.values() if v["interactable AP50"] is not None]
    return {"objects": len(scored), "parts_right": sum(one(v["AP50"]) for v in scored.values()),
            "parts_and_axes_right": sum(one(v["AP50 +axis"]) for v in scored.values()),
            "objects_with_fies": len(with_fies), "fies_right": sum(one(v["interactable AP50"]) for v in with_fies)}


def _voxel_labels(lab: dict, gt):
    """The stored transfer_labels result as a VoxelLabels (names from the regenerated GT object)."""
    from funart.ovoxel.labels import VoxelLabels

    return VoxelLabels(lab["part"], lab["fie"], lab["distance_m"], ("base", *(p.name for p in gt.parts)),
                       tuple(f.name for _, f in gt.all_fies))


def evaluate_weights(recipe, work: Path, weights: Path, out: Path, *, backbone: str, min_score: float, infer_tokens: int | None = None,
                     eval_resolution: int | None = None, merge_geometric: bool = False, mask_threshold: float = 0.5,
                     none_class: str = "discard", progress: bool = True) -> dict:
    """The predictor on every validation split (prepared O-Voxels, or each GT object voxelised at
    ``eval_resolution``); writes ``out`` (JSON) and per-split reports next to it. A bar steps once
    per object on a terminal (``progress``)."""
    import torch

    from funart.eval import evaluate
    from funart.eval.convert import gt_object_ovoxel, object_eval_scene
    from funart.eval.report import write_report
    from funart.fsio import atomic_write_text, read_npz
    from funart.model.inference import InferenceConfig
    from funart.model.superpoints import SuperpointConfig
    from funart.ovoxel.format import read_ovoxel
    from funart.pipeline.methods import DecoderMethod
    from funart.pipeline.predict import predict_ovoxel
    from funart.progress import progress_bar

    torch.set_num_threads(1)
    inference = InferenceConfig(min_score=min_score, num_surface_tokens=infer_tokens, none_class=none_class, mask_threshold=mask_threshold,
                                superpoints=None if merge_geometric else SuperpointConfig())  # as funart predict (DecoderMethod.load)
    method = DecoderMethod.load(weights, backbone, None, "cpu", decoder_only=not merge_geometric, inference=inference)
    predictor, merge = method.predictor, method.merge
    results = {}
    specs = recipe.specs()
    for split in recipe.val_splits:
        scenes = []
        split_specs = [s for s in specs if s.split == split]
        with progress_bar(len(split_specs), f"eval {split}", progress) as advance:
            for spec in split_specs:
                ovp = work / "ovox" / f"{spec.name}.ovoxel.npz"
                if eval_resolution is not None:  # voxelise the GT object here (labels by transfer_labels in object_eval_scene)
                    if spec.yaw_quarters or spec.scale != (1.0, 1.0, 1.0):
                        raise ConfigError(f"--eval-resolution: {spec.name} is yawed or stretched; only the validation objects (yaw 0, scale 1) are supported")
                    gt = recipe.source_of(spec).load(spec)
                    ov, labels = gt_object_ovoxel(gt, eval_resolution), None
                elif not ovp.is_file():
                    advance(spec.name)
                    continue
                else:
                    gt = recipe.source_of(spec).load(spec)
                    ov = read_ovoxel(ovp)
                    labels = _voxel_labels(read_npz(work / "ovox" / f"{spec.name}.labels.npz"), gt)
                pred = predict_ovoxel(method, ov, gt.name, gt.category, surface="mesh").obj
                scenes.append(object_eval_scene(gt, ov, pred, name=spec.name, category=spec.category, labels=labels))
                advance(spec.name)
        rep = evaluate(scenes, setting=f"gt-objects/{split}")
        write_report(rep, out.with_name(f"{out.stem}_{split}"), title=f"FunArt predictor ({Path(weights).name}{', merged with the geometric rules' if merge else ''}), {split}")
        per_object = {s.name: object_headline(_report_dict(evaluate([s], setting=f"gt-objects/{split}", per_category=False))) for s in scenes}
        results[split] = {"num_objects": len(scenes), "weights": str(weights), "infer_tokens": infer_tokens,
                          "inference": asdict(predictor.config), "merge": None if merge is None else asdict(merge),
                          "resolution": eval_resolution or recipe.resolution,
                          "surface_tokens": infer_tokens or predictor.cfg.num_surface_tokens, "report": _report_dict(rep),
                          "per_object": per_object, "objects_right": objects_right(per_object)}
        log.info("%s: %d objects, %s", split, len(scenes), results[split]["objects_right"])
    atomic_write_text(out, json.dumps(results, indent=1, default=json_default))
    print(json.dumps({k: {**headline(v["report"]), "objects_right": v["objects_right"]} for k, v in results.items()}, indent=1, default=json_default))
    return results


def coverage(recipe, work: Path, out: Path, ns: list[int], limit: int, split: str | None = None) -> dict:
    """FIE token coverage of farthest-point sampling at each N on the first validation split."""
    import torch

    from funart.fsio import atomic_write_text, read_npz
    from funart.model.tokens import farthest_point_sampling
    from funart.ovoxel.format import read_ovoxel

    torch.set_num_threads(1)
    split = split or recipe.val_splits[0]
    specs = [s for s in recipe.specs() if s.split == split][:limit]
    rows = []
    for spec in specs:
        ovp = work / "ovox" / f"{spec.name}.ovoxel.npz"
        if not ovp.is_file():
            continue
        ov = read_ovoxel(ovp)
        fie = read_npz(work / "ovox" / f"{spec.name}.labels.npz")["fie"]
        pos = torch.from_numpy(ov.positions_canonical().astype(np.float32))
        ids = np.unique(fie[fie >= 0])
        for N in ns:
            t = time.perf_counter()
            idx = farthest_point_sampling(pos, N).numpy()
            dt = time.perf_counter() - t
            for g in ids:
                rows.append({"object": spec.name, "voxels": len(ov), "fie": int(g), "fie_voxels": int((fie == g).sum()),
                             "N": N, "tokens": int((fie[idx] == g).sum()), "fps_s": dt})
    table = {}
    for N in ns:
        r = [x for x in rows if x["N"] == N]
        if not r:
            continue
        tok = np.array([x["tokens"] for x in r])
        table[N] = {"fies": len(r), "mean_tokens": float(tok.mean()), "median_tokens": float(np.median(tok)),
                    "frac_ge1": float((tok >= 1).mean()), "frac_ge3": float((tok >= 3).mean()),
                    "median_fie_voxels": float(np.median([x["fie_voxels"] for x in r])),
                    "fps_s_per_object": float(np.mean([x["fps_s"] for x in r]))}
        print(f"N={N:5d}: {table[N]}")
    atomic_write_text(out, json.dumps({"table": table, "rows": rows}, indent=1))
    return table
