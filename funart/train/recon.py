"""Reconstructed-TSDF training examples for the part predictor (the seed's second training domain).

    funart train recon --recipe cpu_v4 --scenes 0:4        # funart-synth-train scenes 0, 1, 2, 3
    funart train recon --recipe smoke --smoke              # 1 scene of 1 object, short capture

Each scene ``s`` of the funart-synth-train scene range is composed (``generate_scene(s, n)``, the
scene spec of the funart-synth-val/test splits: 4 objects, 40 frames of 320 x 240), captured
virtually (``Split.sequence``), fused and split into instances by ``funart run``'s own stages
(``funart.pipeline.reconstruct``: ``RunConfig`` defaults, segmenter auto = the capture's 2D
instance masks, TSDF-route O-Voxels at R = 64). Every map instance the mapper matched to a
placed GT object (``gt_name``) becomes a TrainingExample (``funart.baselines.ablations.recon_example``:
labels from the placed GT object, kinematics in the O-Voxel's canonical frame, features of the
recipe's backbone), written like ``funart train features`` writes the GT-mesh ones::

    <work>/examples/train/rc_s<scene>_<object>.npz                  funart.train.store format
    <work>/examples/train/rc_s<scene>_<object>.sel.npz              token selection (preset N / L)
    <work>/examples/train/rc_s<scene>_<object>.<backbone_id[:12]>.done

so ``funart train fit`` picks them up with the GT-mesh examples. Skipped (and recorded):
instances with no GT match, a second smaller instance of an already matched GT object, fewer
than ``min_voxels`` voxels, GT objects without a movable part, and examples whose selected
tokens carry no instance. Bookkeeping lives under ``<work>/recon/`` (per-scene records, per-example
metadata, ``manifest.json`` with counts, label coverage and timings; a scene that raises is
recorded under ``failed/`` and retried on a rerun); finished scenes are skipped on a rerun, so
chunks (``--scenes 0:4``, then ``4:12``) resume and each finished chunk is usable.

Label coverage of an example: the fraction of the GT movable-part surface cells (the movable
parts' rest meshes, placed in the world, sampled and binned into the O-Voxel's R^3 grid) that
have a voxel labelled with that part within one cell. Interior surfaces (a drawer's box) are
never seen by the camera, so a perfect reconstruction stays below 1.
"""

from __future__ import annotations

import collections
import json
import logging
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from funart.errors import listed
from funart.train.evaluate import json_default as _json_default

log = logging.getLogger(__name__)

TRAIN_SPLIT = "funart-synth-train"
HELD_OUT_SPLITS = ("funart-synth-val", "funart-synth-test")
PREFIX = "rc_"


@dataclass(frozen=True)
class ReconExamplesConfig:
    """What every scene is built with (recorded in the manifest; part of each scene record)."""

    objects_per_scene: int = 4
    frames: int = 40
    width: int = 320
    height: int = 240
    resolution: int = 64
    min_frames_seen: int = 3
    min_voxels: int = 32
    label_distance_m: float = 0.03
    backbone: str = "native"
    preset: str = "cpu"
    coverage_samples_per_cell: float = 4.0


SMOKE = ReconExamplesConfig(objects_per_scene=1, frames=12, width=160, height=120)


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------
def parse_scenes(text: str) -> range:
    """"A:B" -> range(A, B) (B exclusive); "A" -> range(A, A + 1)."""
    from funart.errors import ConfigError

    try:
        a, _, b = text.partition(":")
        r = range(int(a), int(b) if b else int(a) + 1)
    except ValueError:
        raise ConfigError(f"--scenes {text!r}: expected A:B (integers, B exclusive)") from None
    if r.start < 0 or len(r) == 0:
        raise ConfigError(f"--scenes {text!r}: expected 0 <= A < B")
    return r


def recon_config(recipe, smoke: bool = False) -> "ReconExamplesConfig":
    """The recipe's reconstructed source settings (backbone / preset from its data table)."""
    from dataclasses import fields, replace

    from funart.errors import ConfigError

    src = recipe.reconstructed()
    given = dict(src.config) if src is not None else {}
    names = {f.name for f in fields(ReconExamplesConfig)}
    if set(given) - names:
        raise ConfigError(f"{recipe.path}: reconstructed source: unknown fields {listed(sorted(set(given) - names))}; allowed: {listed(sorted(names))}")
    base = SMOKE if smoke else ReconExamplesConfig()
    return replace(base, **{"backbone": recipe.backbone, "preset": recipe.preset, **given})


def example_name(seed: int, object_name: str) -> str:
    return f"{PREFIX}s{seed}_{object_name}"


def scene_item(seed: int, cfg: ReconExamplesConfig):
    from funart.eval.splits import CaptureSpec, SceneItem

    return SceneItem(f"train_scene_s{seed}", "procgen-scene", seed=seed, n_objects=cfg.objects_per_scene,
                     capture=CaptureSpec(cfg.frames, cfg.width, cfg.height))


def held_out_scene_seeds() -> set[int]:
    from funart.eval.splits import load_split

    return {int(s.seed) for name in HELD_OUT_SPLITS for s in load_split(name).scenes if s.source == "procgen-scene"}


def label_coverage(ov, part_labels: np.ndarray, gt_obj, cfg: ReconExamplesConfig, seed: int = 0) -> dict:
    """Fraction of the GT movable-part surface cells (O-Voxel grid) labelled with their part.

    ov: the world-frame (TSDF-route) O-Voxel; part_labels: (len(ov),) ``VoxelLabels.part``
    (i + 1 = gt_obj.parts[i]). A GT cell is covered when a voxel labelled with its part lies within
    one cell (Chebyshev; the TSDF surface and the mesh surface bin half a cell apart), exactly
    covered when that voxel is the cell itself. Returns {"coverage", "coverage_exact": float (nan
    without movable cells), "gt_cells", "covered_cells", "covered_cells_exact": int,
    "parts": {name: [covered, covered_exact, total]}}.
    """
    import trimesh
    from scipy.spatial import cKDTree

    from funart.geometry import canonical_to_grid, transform_points

    R = ov.resolution
    part_labels = np.asarray(part_labels)
    total = covered = covered_exact = 0
    parts: dict[str, list[int]] = {}
    for i, part in enumerate(gt_obj.parts):
        if part.kind == "fixed" or part.mesh is None or len(part.mesh.faces) == 0:
            continue
        n = int(np.clip(cfg.coverage_samples_per_cell * part.mesh.area / ov.voxel_size_m**2, 256, 400_000))
        pts, _ = trimesh.sample.sample_surface(part.mesh, n, seed=seed + i)
        c = ov.canonical.forward(transform_points(gt_obj.T_world_obj, np.asarray(pts)))
        cells = np.floor(canonical_to_grid(c, R)).astype(np.int64)
        cells = np.unique(cells[np.all((cells >= 0) & (cells < R), axis=1)], axis=0)
        mine = np.asarray(ov.coords, dtype=np.int64)[part_labels == i + 1]
        hit = exact = 0
        if len(mine) and len(cells):
            d, _ = cKDTree(mine).query(cells, k=1, p=np.inf, distance_upper_bound=1.5)
            hit, exact = int(np.isfinite(d).sum()), int((d == 0).sum())
        parts[part.name] = [hit, exact, int(len(cells))]
        total += len(cells)
        covered += hit
        covered_exact += exact
    return {"coverage": covered / total if total else float("nan"), "coverage_exact": covered_exact / total if total else float("nan"),
            "gt_cells": int(total), "covered_cells": int(covered), "covered_cells_exact": int(covered_exact), "parts": parts}


# ------------------------------------------------------------------------------------------------
# one scene
# ------------------------------------------------------------------------------------------------
class Builder:
    """The split, the backbone, the preset: loaded once; ``scene(seed)`` builds one scene."""

    def __init__(self, work: Path, cfg: ReconExamplesConfig, keep_cache: bool = False):
        from funart.backbone import FeatureExtractor, load_backbone
        from funart.errors import ConfigError
        from funart.eval.splits import load_split
        from funart.train.prepare import model_config

        self.work, self.cfg, self.keep_cache = work, cfg, keep_cache
        self.split = load_split(TRAIN_SPLIT)
        self.held_out = held_out_scene_seeds()
        self.backbone = load_backbone(cfg.backbone, device="cpu")
        self.model_cfg = model_config(cfg.preset)
        if (self.backbone.f0_channels, self.backbone.latent_channels) != (self.model_cfg.f0_dim, self.model_cfg.z_dim):
            raise ConfigError(f"backbone {cfg.backbone} gives F0 {self.backbone.f0_channels} / Z {self.backbone.latent_channels} channels, "
                              f"preset {cfg.preset} expects {self.model_cfg.f0_dim} / {self.model_cfg.z_dim}")
        self.extractor = FeatureExtractor(self.backbone)
        self.bb_tag = self.backbone.backbone_id[:12]
        self.out = work / "examples" / "train"
        self.rec = work / "recon"
        for d in (self.out, self.rec / "scenes", self.rec / "meta"):
            d.mkdir(parents=True, exist_ok=True)

    def scene_record_path(self, seed: int) -> Path:
        return self.rec / "scenes" / f"s{seed}.json"

    def done_path(self, name: str) -> Path:
        return self.out / f"{name}.{self.bb_tag}.done"

    def scene(self, seed: int) -> dict:
        from funart.errors import ConfigError
        from funart.fsio import atomic_write_text

        if self.split.scene_seeds is None or seed not in self.split.scene_seeds:
            raise ConfigError(f"scene seed {seed} is outside the {TRAIN_SPLIT} scene range {self.split.scene_seeds}")
        if seed in self.held_out:
            raise ConfigError(f"scene seed {seed} is a {'/'.join(HELD_OUT_SPLITS)} scene: never train on it")
        t0 = time.perf_counter()
        item = scene_item(seed, self.cfg)
        cache = self.rec / "cache" / f"s{seed}"
        gt = self.split.materialise_scene(item)
        seq = self.split.sequence(item, cache / "sequences")
        t1 = time.perf_counter()
        from funart.pipeline.config import RunConfig
        from funart.pipeline.reconstruction import reconstruct

        run_cfg = RunConfig(device="cpu", resolution=self.cfg.resolution, segmenter="auto", min_frames_seen=self.cfg.min_frames_seen, progress=False)
        recon = reconstruct(seq, run_cfg, cache / "stages")
        objects, ovoxels, dropped, seg_name = recon.instances, recon.ovoxels, recon.dropped, recon.map.segmenter
        t2 = time.perf_counter()
        by_name = {o.name: o for o in gt.objects}
        examples, skipped = [], []
        used: set[str] = set()
        order = sorted(range(len(objects)), key=lambda i: -len(ovoxels[i]))  # the largest instance of a GT object wins
        for i in order:
            inst, ov = objects[i], ovoxels[i]
            base = {"scene": seed, "instance_id": int(inst.instance_id), "voxels": int(len(ov)), "gt_name": inst.gt_name}
            gt_obj = by_name.get(inst.gt_name or "")
            if gt_obj is None:
                skipped.append({**base, "reason": "no GT object matched (gt_name None or unknown)"})
            elif gt_obj.name in used:
                skipped.append({**base, "object": gt_obj.name, "reason": "a larger instance of this GT object was used"})
            else:
                used.add(gt_obj.name)
                rec = self.example(seed, inst, ov, gt_obj)
                (examples if "reason" not in rec else skipped).append(rec)
        missed = sorted(set(by_name) - {r.get("object") for r in examples + skipped})
        for name in missed:
            skipped.append({"scene": seed, "object": name, "category": by_name[name].category, "reason": "no map instance of this GT object"})
        record = {
            "scene": seed, "item": asdict(item), "segmenter": seg_name, "objects": len(gt.objects), "instances": len(objects),
            "dropped_instances": dropped, "examples": [r["name"] for r in examples], "skipped": skipped,
            "capture_s": t1 - t0, "reconstruct_s": t2 - t1, "examples_s": time.perf_counter() - t2, "seconds": time.perf_counter() - t0,
            "config": asdict(self.cfg), "backbone_id": self.backbone.backbone_id,
        }
        atomic_write_text(self.scene_record_path(seed), json.dumps(record, indent=1, default=_json_default))
        if not self.keep_cache:
            shutil.rmtree(cache, ignore_errors=True)
        for s in skipped:
            log.info("scene %d: skipped %s: %s", seed, s.get("object") or f"instance {s.get('instance_id')}", s["reason"])
        return record

    def example(self, seed: int, inst, ov, gt_obj) -> dict:
        """Write one example (npz, selection, done marker last); returns its metadata or a skip record."""
        from funart.baselines.ablations import recon_example
        from funart.fsio import atomic_write_text, read_npz
        from funart.train.store import write_example

        name = example_name(seed, gt_obj.name)
        meta_path = self.rec / "meta" / f"{name}.json"
        base = {"name": name, "scene": seed, "object": gt_obj.name, "category": gt_obj.category, "instance_id": int(inst.instance_id),
                "voxels": int(len(ov)), "frames_seen": int(inst.frames_seen)}
        if self.done_path(name).is_file() and meta_path.is_file():
            return json.loads(meta_path.read_text())
        movable = [p.name for p in gt_obj.parts if p.kind != "fixed"]
        if not movable:
            return {**base, "reason": "GT object has no movable part"}
        if len(ov) < self.cfg.min_voxels:
            return {**base, "reason": f"{len(ov)} voxels < --min-voxels {self.cfg.min_voxels}"}
        t = time.perf_counter()
        ex, labels = recon_example(name, ov, gt_obj, self.extractor, label_distance_m=self.cfg.label_distance_m)
        t_feat = time.perf_counter() - t
        sel_path = self.out / f"{name}.sel.npz"
        from funart.train.prepare import selection_fits, write_selection

        if not selection_fits(sel_path, self.model_cfg):
            write_selection(sel_path, ex, self.model_cfg)
        si = read_npz(sel_path)["surface_index"].astype(np.int64)[: self.model_cfg.num_surface_tokens]  # FPS order: the first N
        tok_part = np.asarray(ex.part_instance)[si]
        if not (tok_part >= 0).any():
            sel_path.unlink(missing_ok=True)
            return {**base, "reason": "no selected token on a movable part", "labelled_part_voxels": int((np.asarray(labels.part) > 0).sum())}
        cov = label_coverage(ov, labels.part, gt_obj, self.cfg, seed=seed)
        write_example(self.out / f"{name}.npz", ex)
        from funart.model.config import MOVABLE_CLASSES

        classes = np.asarray(ex.instances.classes)
        meta = {**base, "movable_parts": movable, "instances": int(ex.instances.num_instances),
                "instances_with_tokens": int(len(np.unique(np.concatenate([tok_part[tok_part >= 0], ex.fie_instance[si][ex.fie_instance[si] >= 0]])))),
                "movable_instances": int(np.isin(classes, MOVABLE_CLASSES).sum()),
                "surface_tokens": int(ex.tokens.num_surface), "labelled_part_voxels": int((np.asarray(labels.part) > 0).sum()),
                "label_coverage": cov["coverage"], "label_coverage_exact": cov["coverage_exact"], "coverage": cov, "features_s": t_feat}
        atomic_write_text(meta_path, json.dumps(meta, indent=1, default=_json_default))
        atomic_write_text(self.done_path(name), self.backbone.backbone_id)
        log.info("  %s: %d voxels, %d instances, label coverage %.2f (exact %.2f), features %.1f s", name, len(ov), meta["instances"],
                 cov["coverage"], cov["coverage_exact"], t_feat)
        return meta


# ------------------------------------------------------------------------------------------------
# manifest
# ------------------------------------------------------------------------------------------------
def write_manifest(work: Path) -> dict:
    """<work>/recon/manifest.json from every scene record and example metadata on disk."""
    from funart.fsio import atomic_write_text

    rec = work / "recon"
    scenes = [json.loads(p.read_text()) for p in sorted((rec / "scenes").glob("s*.json"), key=lambda p: int(p.stem[1:]))]
    metas = {p.stem: json.loads(p.read_text()) for p in (rec / "meta").glob(f"{PREFIX}*.json")}
    names = [n for s in scenes for n in s["examples"]]
    examples = [metas[n] for n in names if n in metas]
    skipped = [k for s in scenes for k in s["skipped"]]
    cov = np.array([e["label_coverage"] for e in examples if e["label_coverage"] == e["label_coverage"]], dtype=np.float64)
    cov_x = np.array([e["label_coverage_exact"] for e in examples if e["label_coverage_exact"] == e["label_coverage_exact"]], dtype=np.float64)
    secs = np.array([s["seconds"] for s in scenes], dtype=np.float64)
    fields = ("name", "scene", "object", "category", "voxels", "instances", "instances_with_tokens", "label_coverage", "label_coverage_exact",
              "frames_seen")
    summary = {
        "scenes": len(scenes), "examples": len(examples), "skipped": len(skipped),
        "examples_per_scene": len(examples) / len(scenes) if scenes else 0.0,
        "seconds_per_scene": {"mean": _stat(secs, np.mean), "median": _stat(secs, np.median), "max": _stat(secs, np.max)},
        "label_coverage": {"mean": _stat(cov, np.mean), "median": _stat(cov, np.median), "p10": _stat(cov, lambda a: np.percentile(a, 10)),
                           "min": _stat(cov, np.min), "max": _stat(cov, np.max)},
        "label_coverage_exact": {"mean": _stat(cov_x, np.mean), "median": _stat(cov_x, np.median), "min": _stat(cov_x, np.min)},
        "per_category": dict(sorted(collections.Counter(e["category"] for e in examples).items())),
        "skip_reasons": dict(collections.Counter(k["reason"].split(" < ")[0] if "<" in k["reason"] else k["reason"] for k in skipped)),
    }
    failed = [json.loads(p.read_text()) for p in sorted((rec / "failed").glob("s*.json"))] if (rec / "failed").is_dir() else []
    summary["failed_scenes"] = [f["scene"] for f in failed]
    out = {"schema": "funart.recon_examples", "version": 1, "summary": summary,
           "examples": [{k: e.get(k) for k in fields} for e in examples], "skipped": skipped, "failed": failed,
           "scenes": [{k: s[k] for k in ("scene", "objects", "instances", "dropped_instances", "examples", "seconds", "capture_s",
                                          "reconstruct_s", "examples_s", "segmenter")} for s in scenes],
           "config": scenes[-1]["config"] if scenes else None, "backbone_id": scenes[-1]["backbone_id"] if scenes else None}
    atomic_write_text(rec / "manifest.json", json.dumps(out, indent=1, default=_json_default).replace("NaN", "null"))
    return out


def _until(text: str | None) -> float | None:
    """"HH:MM" (UTC, today) -> epoch seconds."""
    if text is None:
        return None
    from datetime import datetime, timezone

    from funart.errors import ConfigError

    try:
        hh, mm = (int(x) for x in text.split(":"))
        return datetime.now(timezone.utc).replace(hour=hh, minute=mm, second=0, microsecond=0).timestamp()
    except ValueError:
        raise ConfigError(f"--until {text!r}: expected HH:MM (UTC)") from None


def _stat(a: np.ndarray, f) -> float | None:
    return float(f(a)) if len(a) else None


def _build_scene(builder: "Builder", work: Path, seed: int, where: str) -> None:
    """One scene of ``build``: skipped when built before; a failure is recorded (retried on a rerun)."""
    from funart.fsio import atomic_write_text

    if builder.scene_record_path(seed).is_file():
        log.info("%s scene %d: done before, skipped", where, seed)
        return
    try:
        r = builder.scene(seed)
    except Exception as exc:  # one bad scene must not stop the chunk: recorded, retried on a rerun
        log.exception("scene %d failed", seed)
        (work / "recon" / "failed").mkdir(parents=True, exist_ok=True)
        atomic_write_text(work / "recon" / "failed" / f"s{seed}.json", json.dumps({"scene": seed, "error": f"{type(exc).__name__}: {exc}"}))
        return
    (work / "recon" / "failed" / f"s{seed}.json").unlink(missing_ok=True)
    log.info("%s scene %d: %d objects, %d instances -> %d examples, %d skipped (%.0f s: capture %.0f, map %.0f, examples %.0f)",
             where, seed, r["objects"], r["instances"], len(r["examples"]), len(r["skipped"]), r["seconds"], r["capture_s"],
             r["reconstruct_s"], r["examples_s"])
    write_manifest(work)


def build(work: Path, cfg: ReconExamplesConfig, seeds, keep_cache: bool = False, until: str | None = None,
          progress: bool = True) -> dict:
    """Build every scene of ``seeds`` not built yet (resumable); returns the manifest. A bar steps
    once per scene on a terminal (``progress``)."""
    from funart.progress import progress_bar

    builder = Builder(work, cfg, keep_cache=keep_cache)
    t0 = time.perf_counter()
    stop = _until(until)
    with progress_bar(len(seeds), "recon scenes", progress) as advance:
        for k, seed in enumerate(seeds):
            if stop is not None and time.time() >= stop:
                log.info("--until %s reached: stopping before scene %d", until, seed)
                break
            _build_scene(builder, work, seed, f"[{k + 1}/{len(seeds)}]")
            advance(f"scene {seed}")
    m = write_manifest(work)
    s = m["summary"]
    print(f"{s['scenes']} scenes, {s['examples']} examples ({s['examples_per_scene']:.2f} / scene), {s['skipped']} skipped; "
          f"{s['seconds_per_scene']['mean'] or 0:.0f} s / scene; label coverage median {s['label_coverage']['median']}; "
          f"per category {s['per_category']}; this run {time.perf_counter() - t0:.0f} s -> {work / 'recon' / 'manifest.json'}")
    return m
