"""``funart run``: posed RGB-D frames -> instance map -> O-Voxels -> features -> parts -> twins.

Stages (each timed; the expensive ones cached under ``<OUT>.cache/`` so an interrupted or
repeated run resumes):

1. ``map``       fuse the frames into an instance-labelled TSDF (2D masks or the 3D segmenter)
2. ``objects``   extract object instances, fit the canonical frame, convert to O-Voxel
3. ``features``  frozen SC-VAE features (Z, F0) per object
4. ``predict``   the part decoder -> movable parts, FIEs, joints, scores (world frame)
5. ``export``    CoACD / voxel-box collision parts, URDF + MJCF + USD, validators
6. ``check``     MuJoCo joint sweeps, direction resolution, confidence fusion
7. ``report``    scene_graph.json, report.json, report.html, previews

The output folder is written atomically: it appears whole or not at all. When a stage fails on
bad input the folder still appears, with ``report.json`` / ``report.html`` saying which stage
failed and why (status "failed"), and whatever earlier stages produced.
"""

from __future__ import annotations

import dataclasses
import hashlib
import html
import json
import logging
import resource
import shutil
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from funart.assets_path import asset_path
from funart.errors import ConfigError, FunArtError, InputError
from funart.fsio import atomic_output_dir, atomic_write_text, set_output_status
from funart.scene import ArticulatedObject, Room, SceneGraph, sanitize_name, write_scene

log = logging.getLogger(__name__)

STAGES = ("map", "objects", "features", "predict", "export", "check", "report")
DEFAULT_WEIGHTS = asset_path("predictor/cpu.safetensors")
"""the shipped CPU-preset predictor weights (installed funart.assets, else the checkout's assets/)"""


@dataclass(frozen=True)
class RunConfig:
    """Settings of ``funart run`` (lengths in m)."""

    device: str = "auto"
    """"auto" (CUDA when available), "cpu" or "cuda[:i]" for the backbone and the predictor"""
    backbone: str = "native"
    """"native" (the shipped small SC-VAE) or a folder with official TRELLIS.2 checkpoints"""
    weights: str | None = None
    """predictor checkpoint (.safetensors); default: the shipped CPU-preset weights"""
    preset: str | None = None
    """predictor preset the checkpoint must have (default: whatever it declares)"""
    resolution: int = 64
    """O-Voxel resolution R (the paper uses 512; the native backbone is trained at 64)"""
    voxel_size_m: float = 0.01
    """TSDF voxel size"""
    segmenter: Literal["auto", "masks", "geometric"] = "auto"
    """instance labels from the sequence's 2D masks, the 3D geometric segmenter, or masks when present"""
    min_frames_seen: int = 3
    """objects seen in fewer frames are dropped (recorded in the report)"""
    min_score: float = 0.25
    """predicted parts / FIEs scoring below this are discarded"""
    decoder_only: bool = False
    """use the learned decoder's parts alone (default: merged with the geometric rules' parts,
    ``funart.model.ensemble``)"""
    sim: bool = True
    """run the MuJoCo joint sweeps (off: --no-sim)"""
    max_coacd_hulls: int = 16
    cache_dir: str | None = None
    """stage cache; default ``<OUT>.cache`` next to the output folder"""
    progress: bool = True
    layout: str | None = None
    """sequence folder layout (``funart.datasets.rgbd.LAYOUTS``); default: detected from its files"""
    intrinsics: str | None = None
    """intrinsics where the sequence has none (TUM) or to replace its own (``SequenceOptions.intrinsics``)"""
    depth_scale: float | None = None
    """raw depth units per metre of 16-bit depth PNGs; default: the layout's"""
    up: str = "auto"
    """the sequence world's up axis ("auto": the layout's, else estimated from the poses)"""
    max_time_diff_s: float = 0.02
    """timestamped layouts (TUM): the most associated colour / depth / pose samples may differ in time"""
    force: bool = False
    """fuse a sequence that fails the plausibility checks (``funart.datasets.rgbd.plausibility``)"""

    def sequence_options(self):
        from funart.datasets.rgbd import SequenceOptions

        return SequenceOptions(layout=self.layout, intrinsics=self.intrinsics, depth_scale=self.depth_scale, up=self.up,
                               max_time_diff_s=self.max_time_diff_s)

    def __post_init__(self) -> None:
        if self.segmenter not in ("auto", "masks", "geometric"):
            raise ConfigError(f"RunConfig.segmenter: {self.segmenter!r}, expected auto, masks or geometric")
        if not isinstance(self.resolution, int) or self.resolution < 16 or self.resolution & (self.resolution - 1):
            raise ConfigError(f"RunConfig.resolution: expected a power of two >= 16, got {self.resolution!r}")
        if not (0 < self.voxel_size_m <= 0.1):
            raise ConfigError(f"RunConfig.voxel_size_m: expected (0, 0.1] m, got {self.voxel_size_m!r}")
        self.sequence_options()  # bad --up / --depth-scale fail before any work


@dataclass
class StageRecord:
    name: str
    status: str = "pending"  # pending | ok | cached | skipped | failed
    seconds: float = 0.0
    peak_rss_mb: float = 0.0
    detail: str = ""


@dataclass
class RunResult:
    out_dir: Path
    status: str  # ok | failed
    stages: list[StageRecord]
    error: str | None = None
    report: dict = field(default_factory=dict)

    @property
    def report_html(self) -> Path:
        return self.out_dir / "report.html"


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class _Stages:
    """Times stages, prints one line per stage, records failures without tracebacks."""

    def __init__(self, progress: bool):
        self.records = {name: StageRecord(name) for name in STAGES}
        self.progress = progress
        self.console = None
        if progress:
            from rich.console import Console

            self.console = Console(stderr=True)

    def say(self, text: str) -> None:
        if self.console is not None:
            self.console.print(text, highlight=False)
        else:
            log.info(text)

    @contextmanager
    def run(self, name: str) -> Iterator[StageRecord]:
        rec = self.records[name]
        i = STAGES.index(name) + 1
        self.say(f"[bold]\\[{i}/{len(STAGES)}] {name}[/bold] ..." if self.console else f"[{i}/{len(STAGES)}] {name} ...")
        t0 = time.perf_counter()
        try:
            yield rec
        except FunArtError as exc:
            rec.status, rec.detail = "failed", str(exc)
            raise
        finally:
            rec.seconds = time.perf_counter() - t0
            rec.peak_rss_mb = _peak_rss_mb()
        if rec.status == "pending":
            rec.status = "ok"
        self.say(f"    {name}: {rec.status} in {rec.seconds:.2f} s{(' - ' + rec.detail) if rec.detail else ''}")

    def skip(self, name: str, why: str) -> None:
        rec = self.records[name]
        rec.status, rec.detail = "skipped", why
        self.say(f"    {name}: skipped ({why})")


def sequence_fingerprint(seq_dir: Path) -> str:
    """Content-light fingerprint of a sequence folder: sequence.json bytes + file names and sizes."""
    h = hashlib.sha256()
    meta = seq_dir / "sequence.json"
    if meta.is_file():
        h.update(meta.read_bytes())
    for p in sorted(seq_dir.rglob("*")):
        if p.is_file():
            h.update(f"{p.relative_to(seq_dir)}:{p.stat().st_size}".encode())
    return h.hexdigest()[:16]


def _key(*parts: Any) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------------------
# stages
# ------------------------------------------------------------------------------------------------
def stage_map(seq_dir: Path, cfg: RunConfig, cache: Path):
    """The instance-labelled TSDF (cached); returns (tsdf, sequence, segmenter name)."""
    from funart.datasets.rgbd import read_sequence
    from funart.datasets.rgbd.plausibility import require_plausible
    from funart.mapping import TSDFConfig, build_map, load_map, make_segmenter, save_map

    seq = read_sequence(seq_dir, cfg.sequence_options())
    plausibility = require_plausible(seq, cfg.force)
    seq = dataclasses.replace(seq, reader={**seq.reader, "plausibility": plausibility.to_dict()})
    segmenter = make_segmenter(cfg.segmenter, bool(getattr(seq, "has_instance", False)), str(seq_dir))
    folder = cache / f"map_{_key(sequence_fingerprint(seq_dir), cfg.voxel_size_m, segmenter.name, cfg.sequence_options().key())}"
    if (folder / "map.json").is_file() or any(folder.glob("*.json")):
        try:
            return load_map(folder), seq, segmenter.name, True
        except FunArtError as exc:
            log.warning("cached map %s unreadable (%s): rebuilding", folder, exc)
    tsdf, _stats = build_map(seq, segmenter, TSDFConfig(voxel_size_m=cfg.voxel_size_m))
    save_map(tsdf, folder)
    return tsdf, seq, segmenter.name, False


def stage_objects(tsdf, cfg: RunConfig, cache: Path, map_key: str):
    """Extracted objects and their O-Voxels (direct TSDF route), cached per map and resolution."""
    from funart.mapping import extract_objects
    from funart.ovoxel import TSDFToOVoxelConfig, read_ovoxel, tsdf_to_ovoxel, write_ovoxel

    objects = extract_objects(tsdf, min_frames_seen=cfg.min_frames_seen)
    dropped = sorted(set(int(i) for i in tsdf.instance_ids()) - {o.instance_id for o in objects})
    folder = cache / f"ovoxel_{_key(map_key, cfg.resolution, cfg.min_frames_seen)}"
    ovoxels = []
    for obj in objects:
        path = folder / f"instance{obj.instance_id}.npz"
        ov = None
        if path.is_file():
            try:
                ov = read_ovoxel(path)
            except FunArtError as exc:
                log.warning("cached O-Voxel %s unreadable (%s): converting again", path, exc)
        if ov is None:
            ov = tsdf_to_ovoxel(tsdf, obj.points_world, None, TSDFToOVoxelConfig(resolution=cfg.resolution))
            write_ovoxel(path, ov)
        ovoxels.append(ov)
    return objects, ovoxels, dropped


def stage_features(ovoxels, cfg: RunConfig, cache: Path):
    """The backbone and its feature extractor; features of every object land in the disk cache."""
    from funart.backbone.features import FeatureExtractor, load_backbone

    backbone = load_backbone(cfg.backbone, device=cfg.device)
    extractor = FeatureExtractor(backbone, cache_dir=cache / "features")
    if ovoxels:
        extractor.extract_batch(ovoxels)
    return backbone, extractor


def stage_predict(objects, ovoxels, extractor, cfg: RunConfig) -> list[ArticulatedObject]:
    """Parts of every object; object frames are world-aligned at each footprint's centre."""
    from funart.model.ensemble import MergeConfig
    from funart.model.inference import InferenceConfig, PartPredictor
    from funart.model.pipeline import predict_ovoxel, world_aligned_frame

    weights = Path(cfg.weights) if cfg.weights else DEFAULT_WEIGHTS
    if not weights.is_file():
        raise InputError(f"predictor weights {weights} not found (pass --weights, or train them: funart train)")
    predictor = PartPredictor.from_weights(weights, preset=cfg.preset, device=cfg.device, config=InferenceConfig(min_score=cfg.min_score))
    merge = None if cfg.decoder_only else MergeConfig()
    out = []
    for i, (obj, ov) in enumerate(zip(objects, ovoxels)):
        T_world_obj = world_aligned_frame(obj.points_world)
        pred = predict_ovoxel(predictor, extractor, ov, f"obj{i}", "object", T_world_obj, ov.canonical.in_frame(T_world_obj),
                              merge=merge, surface="fused").obj
        pred.extras.update({"instance_id": obj.instance_id, "gt_name": obj.gt_name, "frames_seen": obj.frames_seen, "num_voxels": len(ov)})
        out.append(pred)
    return out


def fit_room(tsdf, margin_m: float = 0.02) -> Room | None:
    """An axis-aligned room box around the map's background surface (label 0), or None.

    Floor and ceiling from the 1st / 99th height percentiles, walls from the x / y percentiles;
    good for rectangular rooms scanned whole, a coarse bound otherwise (recorded in the report).
    """
    crossings = tsdf.crossings()
    pts = crossings.points[crossings.labels == 0]
    if len(pts) < 100:
        return None
    lo = np.percentile(pts, 1, axis=0) - margin_m
    hi = np.percentile(pts, 99, axis=0) + margin_m
    size = hi - lo
    if np.any(size[:2] < 0.5) or size[2] < 0.5:
        return None
    return Room(float(size[0]), float(size[1]), float(size[2]), origin_m=tuple(float(v) for v in lo), has_ceiling=False)


def attach_meshes(scene: SceneGraph, collision) -> None:
    """Give mask-only bodies of predicted objects visible meshes: the voxel surfaces of their
    cells (``collision.voxel_meshes``; for the base, the cells no part claims), so the pictures
    show them and a re-check of the written scene decomposes the same bodies."""
    from funart.scene import BASE

    for obj in scene.objects:
        for part in obj.parts:
            mesh = collision.voxel_meshes.get((obj.name, part.name))
            if part.mesh is None and mesh is not None and len(mesh.faces):
                part.mesh = mesh
        mesh = collision.voxel_meshes.get((obj.name, BASE))
        if obj.base_mesh is None and mesh is not None and len(mesh.faces):
            obj.base_mesh = mesh


# ------------------------------------------------------------------------------------------------
# report
# ------------------------------------------------------------------------------------------------
def _part_row(part) -> dict:
    j = part.joint
    sim = part.extras.get("sim_check", {})
    return {
        "name": part.name,
        "label": part.label,
        "kind": part.kind,
        "joint": {"type": j.type, "axis": list(j.axis), "origin": list(j.origin), "lower": j.lower, "upper": j.upper},
        "free_range": None if part.free_range is None else list(part.free_range),
        "scores": None if part.scores is None else asdict(part.scores),
        "fies": [{"name": f.name, "label": f.label, "position": None if f.T_obj_fie is None else np.asarray(f.T_obj_fie)[:3, 3].tolist()} for f in part.fies],
        "simulation": {k: sim.get(k) for k in ("confidence", "flags", "free_range", "direction") if k in sim},
    }


def build_report(seq_dir: Path, cfg: RunConfig, stages: _Stages, scene: SceneGraph | None, notes: list[str], error: str | None) -> dict:
    objects = []
    if scene is not None:
        for obj in scene.objects:
            objects.append(
                {
                    "name": obj.name,
                    "category": obj.category,
                    "prediction": obj.extras.get("prediction", {}),
                    "gt_name": obj.extras.get("gt_name"),
                    "frames_seen": obj.extras.get("frames_seen"),
                    "num_voxels": obj.extras.get("num_voxels"),
                    "parts": [_part_row(p) for p in obj.parts],
                    "base_fies": [{"name": f.name, "label": f.label} for f in obj.base_fies],
                    "preview": f"previews/{obj.name}.png",
                }
            )
    failed = [r for r in stages.records.values() if r.status == "failed"]
    return {
        "schema": "funart.run_report",
        "version": 1,
        "status": "failed" if error else "ok",
        "error": error,
        "failed_stage": failed[0].name if failed else None,
        "sequence": str(seq_dir),
        "config": asdict(cfg),
        "stages": [asdict(r) for r in stages.records.values()],
        "num_objects": len(objects),
        "num_movable_parts": sum(len(o["parts"]) for o in objects),
        "objects": objects,
        "notes": notes,
    }


def report_html(report: dict, sim_pictures: dict[str, str]) -> str:
    esc = html.escape
    rows = []
    for st in report["stages"]:
        rows.append(f"<tr><td>{esc(st['name'])}</td><td class='{esc(st['status'])}'>{esc(st['status'])}</td><td>{st['seconds']:.2f}</td><td>{st['peak_rss_mb']:.0f}</td><td>{esc(st['detail'])}</td></tr>")
    status = report["status"]
    head = f"<p class='{status}'>Status: <b>{esc(status)}</b>" + (f" at stage <b>{esc(str(report['failed_stage']))}</b>: {esc(str(report['error']))}" if report["error"] else "") + "</p>"
    body = [head, f"<p>Sequence: <code>{esc(report['sequence'])}</code>. {report['num_objects']} objects, {report['num_movable_parts']} movable parts.</p>"]
    body.append("<h2>Stages</h2><table><tr><th>stage</th><th>status</th><th>s</th><th>peak RSS MB</th><th>detail</th></tr>" + "".join(rows) + "</table>")
    if report["notes"]:
        body.append("<h2>Notes</h2><ul>" + "".join(f"<li>{esc(n)}</li>" for n in report["notes"]) + "</ul>")
    for obj in report["objects"]:
        body.append(f"<h2>{esc(obj['name'])}</h2><p>{esc(str(obj.get('gt_name') or ''))} · {obj.get('num_voxels')} voxels · seen in {obj.get('frames_seen')} frames · prediction {esc(str(obj['prediction'].get('status', '')))}</p>")
        body.append(f"<img src='{esc(obj['preview'])}' alt='preview of {esc(obj['name'])}'>")
        if obj["parts"]:
            prow = []
            for p in obj["parts"]:
                j, s, sim = p["joint"], p["scores"] or {}, p["simulation"]
                unit = "m" if j["type"] == "prismatic" else "deg"
                conv = (lambda v: v) if unit == "m" else np.degrees
                rng = "-" if j["lower"] is None else f"{conv(j['lower']):.3g}..{conv(j['upper']):.3g} {unit}"
                free = "-" if not p["free_range"] else f"{conv(p['free_range'][0]):.3g}..{conv(p['free_range'][1]):.3g} {unit}"
                fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
                flags = ", ".join(sim.get("flags") or []) or "-"
                pic = sim_pictures.get(f"{obj['name']}/{p['name']}")
                prow.append(
                    f"<tr><td>{esc(p['name'])}</td><td>{esc(p['label'])}</td><td>{esc(p['kind'])}</td>"
                    f"<td>{', '.join(f'{a:.2f}' for a in j['axis'])}</td><td>{', '.join(f'{a:.2f}' for a in j['origin'])}</td>"
                    f"<td>{rng}</td><td>{free}</td><td>{fmt(s.get('predictor'))}</td><td>{fmt(s.get('simulation'))}</td><td>{fmt(s.get('fused'))}</td>"
                    f"<td>{esc(flags)}</td><td>{', '.join(esc(f['label']) for f in p['fies']) or '-'}</td>"
                    f"<td>{'<a href=%s>sweep</a>' % esc('sim/' + pic) if pic else '-'}</td></tr>"
                )
            body.append(
                "<table><tr><th>part</th><th>label</th><th>kind</th><th>axis</th><th>origin (m)</th><th>range</th><th>collision-free</th>"
                "<th>predictor</th><th>simulation</th><th>fused</th><th>sim flags</th><th>FIEs</th><th>picture</th></tr>" + "".join(prow) + "</table>"
            )
        else:
            body.append("<p>No movable parts predicted.</p>")
    style = (
        "body{font:14px system-ui,sans-serif;margin:24px;max-width:1200px}table{border-collapse:collapse;margin:8px 0}"
        "td,th{border:1px solid #ccc;padding:3px 6px;font-size:13px}.ok{color:#070}.failed{color:#b00}.skipped{color:#777}img{max-width:100%}"
    )
    return f"<!doctype html><html><head><meta charset='utf-8'><title>FunArt report</title><style>{style}</style></head><body><h1>FunArt report</h1>{''.join(body)}<p>Open it in 3D: <code>funart view &lt;this folder&gt;</code></p></body></html>"


def write_previews(scene: SceneGraph, out: Path) -> None:
    """One image per object: rest and open states with the predicted (or GT) axes drawn."""
    from funart.render import render_object_states, save_png

    for obj in scene.objects:
        if obj.base_mesh is None and not any(p.mesh is not None for p in obj.parts):
            continue
        try:
            save_png(out / "previews" / f"{obj.name}.png", render_object_states(obj, title=obj.name))
        except FunArtError as exc:
            log.warning("preview of %s failed: %s", obj.name, exc)


# ------------------------------------------------------------------------------------------------
# the run
# ------------------------------------------------------------------------------------------------
def run_pipeline(seq_dir: str | Path, out_dir: str | Path, config: RunConfig = RunConfig()) -> RunResult:
    """Run every stage on a sequence folder; the output folder is written atomically."""
    seq_dir, out_dir = Path(seq_dir), Path(out_dir)
    cache = Path(config.cache_dir) if config.cache_dir else out_dir.with_name(out_dir.name + ".cache")
    cache.mkdir(parents=True, exist_ok=True)
    stages = _Stages(config.progress)
    notes: list[str] = []
    scene: SceneGraph | None = None
    error: str | None = None
    sim_pictures: dict[str, str] = {}
    with atomic_output_dir(out_dir) as tmp:
        try:
            with stages.run("map") as rec:
                tsdf, seq, seg_name, cached = stage_map(seq_dir, config, cache)
                rec.status = "cached" if cached else "ok"
                rec.detail = f"{len(seq)} frames, {len(tsdf.instance_ids())} instances ({seg_name} labels)"
            notes.extend(f"fused despite implausible input (--force): {p}" for p in seq.reader["plausibility"]["problems"])
            map_key = _key(sequence_fingerprint(seq_dir), config.voxel_size_m, seg_name, config.sequence_options().key())
            with stages.run("objects") as rec:
                objects, ovoxels, dropped = stage_objects(tsdf, config, cache, map_key)
                rec.detail = f"{len(objects)} objects at R={config.resolution}"
                if dropped:
                    notes.append(f"instances {dropped} dropped: seen in fewer than {config.min_frames_seen} frames or no surface")
                if not objects:
                    notes.append("no objects were found in the map (empty scene, or nothing seen in enough frames)")
            with stages.run("features") as rec:
                backbone, extractor = stage_features(ovoxels, config, cache)
                rec.detail = f"{backbone.kind} backbone on {backbone.device}"
            with stages.run("predict") as rec:
                predicted = stage_predict(objects, ovoxels, extractor, config)
                n_parts = sum(len(p.parts) for p in predicted)
                rec.detail = f"{n_parts} movable parts, {sum(len(p.all_fies) for p in predicted)} FIEs"
                if objects and n_parts == 0:
                    notes.append("no articulated parts were predicted in this scene")
            room = fit_room(tsdf)
            if room is None:
                notes.append("no room box could be fitted to the background: sweeps check objects against each other only")
            scene = SceneGraph(sanitize_name(seq_dir.resolve().name), predicted, room=room, source={"sequence": str(seq_dir), "pipeline": "funart run"})
            ov_by_name = {p.name: dataclasses.replace(ov, canonical=ov.canonical.in_frame(p.T_world_obj)) for p, ov in zip(predicted, ovoxels)}
            collision = None
            with stages.run("export") as rec:
                if not scene.objects:
                    rec.status, rec.detail = "skipped", "no objects"
                else:
                    from funart.export.bundle import export_scene
                    from funart.export.collision import CollisionConfig, decompose_scene
                    from funart.export.voxels import ObjectVoxels

                    collision = decompose_scene(
                        scene, CollisionConfig(max_convex_hull=config.max_coacd_hulls), cache_dir=cache / "coacd",
                        progress=config.progress, voxels={name: ObjectVoxels.from_ovoxel(ov) for name, ov in ov_by_name.items()},
                    )
                    export = export_scene(scene, collision, tmp / "_export")
                    for sub in ("urdf", "mjcf", "usd"):
                        if (tmp / "_export" / sub).exists():
                            shutil.move(str(tmp / "_export" / sub), str(tmp / sub))
                    shutil.move(str(tmp / "_export" / "export_report.json"), str(tmp / "export_report.json"))
                    shutil.rmtree(tmp / "_export", ignore_errors=True)
                    rec.detail = "valid" if export.ok else "validation issues: see export_report.json"
            with stages.run("check") as rec:
                if not config.sim:
                    rec.status, rec.detail = "skipped", "--no-sim"
                elif collision is None or not any(o.parts for o in scene.objects):
                    rec.status, rec.detail = "skipped", "no movable parts to sweep"
                else:
                    from funart.sim_check import CheckConfig, check_scene, write_back
                    from funart.sim_check.report import write_report

                    attach_meshes(scene, collision)  # part meshes for the sweep pictures
                    sim_report = check_scene(scene, collision, CheckConfig(resolve_direction=True), progress=config.progress)
                    changes = write_back(scene, sim_report)
                    write_report(sim_report, scene, tmp / "sim")
                    sim_pictures = {
                        f"{js.object}/{js.part}": f"pictures/{js.object}__{js.part}.png"
                        for js in sim_report.joints
                        if (tmp / "sim" / "pictures" / f"{js.object}__{js.part}.png").is_file()
                    }
                    rec.detail = f"{len(sim_report.joints)} joints swept, {len(changes)} write-backs"
            with stages.run("report") as rec:
                if collision is not None:
                    attach_meshes(scene, collision)
                write_scene(scene, tmp)
                write_previews(scene, tmp)
        except FunArtError as exc:
            error = str(exc)
            for r in stages.records.values():
                if r.status == "pending":
                    r.status, r.detail = "not run", "an earlier stage failed"
            stages.say(f"[red]error:[/red] {exc}" if stages.console else f"error: {exc}")
        report = build_report(seq_dir, config, stages, scene, notes, error)
        atomic_write_text(tmp / "report.json", json.dumps(report, indent=1, default=str))
        atomic_write_text(tmp / "report.html", report_html(report, sim_pictures))
        if error is not None:
            set_output_status(tmp, "failed", error)
    return RunResult(out_dir, report["status"], list(stages.records.values()), error, report)


def print_summary(result: RunResult, echo: Callable[[str], None] = print) -> None:
    echo(f"status: {result.status}" + (f" ({result.error})" if result.error else ""))
    for r in result.stages:
        echo(f"  {r.name:9s} {r.status:8s} {r.seconds:7.2f} s  {r.detail}")
    echo(f"report: {result.report_html}")
