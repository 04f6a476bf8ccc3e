"""``funart run``: posed RGB-D frames -> instance map -> O-Voxels -> features -> parts -> twins.

Stages (each timed; the expensive ones cached under ``<OUT>.cache/`` so an interrupted or
repeated run resumes):

1. ``map``       fuse the frames into an instance-labelled TSDF (2D masks or the 3D segmenter)
2. ``objects``   extract object instances, convert each to an O-Voxel
3. ``features``  load the backbone and predictor; frozen SC-VAE features (Z, F0) per object
4. ``predict``   ``predict_instances`` -> movable parts, FIEs, joints, scores
5. ``export``    CoACD / voxel-box collision parts, URDF + MJCF + USD, validators
6. ``check``     ``verify``: MuJoCo joint sweeps, direction resolution, confidence fusion
7. ``report``    scene_graph.json, report.json, report.html, previews

The output folder is written atomically: it appears whole or not at all. When a stage fails on
bad input the folder still appears, with ``report.json`` / ``report.html`` saying which stage
failed and why (status "failed"), and whatever earlier stages produced.
"""

from __future__ import annotations

import json
import logging
import resource
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from funart.errors import FunArtError
from funart.fsio import atomic_output_dir, atomic_write_text, committed_path, set_output_status
from funart.pipeline.config import RunConfig
from funart.scene import SceneGraph, sanitize_name, write_scene

log = logging.getLogger(__name__)

STAGES = ("map", "objects", "features", "predict", "export", "check", "report")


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


def _extractor(config: RunConfig, cache: Path):
    from funart.backbone.features import FeatureExtractor, load_backbone

    return FeatureExtractor(load_backbone(config.backbone, device=config.device), cache_dir=cache / "features")


def _method(config: RunConfig, extractor):
    from funart.pipeline.methods import DecoderMethod

    return DecoderMethod.load(config.weights, config.backbone, config.preset, config.device, config.min_score,
                              decoder_only=config.decoder_only, extractor=extractor)


def run_pipeline(seq_dir: str | Path, out_dir: str | Path, config: RunConfig = RunConfig()) -> RunResult:
    """Run every stage on a sequence folder; the output folder is written atomically."""
    from funart.pipeline.reconstruction import build_map, extract_instances, fit_room
    from funart.pipeline.report import build_report, report_html, write_previews
    from funart.pipeline.verification import repair, repair_line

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
                mapped = build_map(seq_dir, config, cache)
                rec.status = "cached" if mapped.cached else "ok"
                rec.detail = f"{len(mapped.sequence)} frames, {len(mapped.tsdf.instance_ids())} instances ({mapped.segmenter} labels)"
            notes.extend(f"fused despite implausible input (--force): {p}" for p in mapped.sequence.reader["plausibility"]["problems"])
            with stages.run("objects") as rec:
                recon = extract_instances(mapped, config, cache)
                rec.detail = f"{len(recon.instances)} objects at R={config.resolution}"
                if recon.dropped:
                    notes.append(f"instances {recon.dropped} dropped: seen in fewer than {config.min_frames_seen} frames or no surface")
                if not recon.instances:
                    notes.append("no objects were found in the map (empty scene, or nothing seen in enough frames)")
            with stages.run("features") as rec:
                extractor = _extractor(config, cache)
                if recon.ovoxels:
                    extractor.extract_batch(recon.ovoxels)  # into the disk cache, batched
                rec.detail = f"{extractor.backbone.kind} backbone on {extractor.backbone.device}"
            room = fit_room(mapped.tsdf)
            if room is None:
                notes.append("no room box could be fitted to the background: sweeps check objects against each other only")
            with stages.run("predict") as rec:
                preds = _predict(_method(config, extractor), recon, config.progress)
                predicted = [p.obj for p in preds]
                n_parts = sum(len(p.parts) for p in predicted)
                rec.detail = f"{n_parts} movable parts, {sum(len(p.all_fies) for p in predicted)} FIEs"
                if config.repair:
                    rec.detail += "; " + repair_line(repair(preds, room, tsdf=mapped.tsdf))
                if recon.instances and n_parts == 0:
                    notes.append("no articulated parts were predicted in this scene")
            scene = SceneGraph(sanitize_name(seq_dir.resolve().name), predicted, room=room, source={"sequence": str(seq_dir), "pipeline": "funart run"})
            collision = None
            with stages.run("export") as rec:
                if not scene.objects:
                    rec.status, rec.detail = "skipped", "no objects"
                else:
                    collision, ok = _export(scene, preds, config, cache, tmp)
                    rec.detail = "valid" if ok else "validation issues: see export_report.json"
            if collision is not None:
                from funart.pipeline.verification import attach_meshes

                attach_meshes(scene, collision)  # after the export (its visuals are the inputs'): pictures, scene_graph
            with stages.run("check") as rec:
                if not config.sim:
                    rec.status, rec.detail = "skipped", "--no-sim"
                elif collision is None or not any(o.parts or o.jointed_fies for o in scene.objects):
                    rec.status, rec.detail = "skipped", "no movable parts to sweep"
                else:
                    sim_pictures, rec.detail = _check(scene, collision, config, tmp, preds, mapped.tsdf)
            with stages.run("report"):
                write_scene(scene, tmp)
                write_previews(scene, tmp)
        except FunArtError as exc:
            error = str(exc)
            for r in stages.records.values():
                if r.status == "pending":
                    r.status, r.detail = "not run", "an earlier stage failed"
            stages.say(f"[red]error:[/red] {exc}" if stages.console else f"error: {exc}")
        report = build_report(seq_dir, config, list(stages.records.values()), scene, notes, error)
        if config.ground_truth is not None and scene is not None:
            from funart.pipeline.scorecard import scorecard
            from funart.scene import load_scene

            report["scorecard"] = scorecard(load_scene(config.ground_truth), scene)
        atomic_write_text(tmp / "report.json", json.dumps(report, indent=1, default=str))
        atomic_write_text(tmp / "report.html", report_html(report, sim_pictures))
        if error is not None:
            set_output_status(tmp, "failed", error)
    # a failed rerun over a good result went to OUT.failed beside it (fsio.atomic_output_dir)
    return RunResult(committed_path(tmp), report["status"], list(stages.records.values()), error, report)


def _predict(method, recon, progress: bool) -> list:
    """``predict_instances`` with the map facts ``funart run`` reports per object."""
    from funart.pipeline.predict import predict_instances

    preds = predict_instances(method, recon.instances, recon.ovoxels, progress=progress)
    for p in preds:
        inst = p.instance
        p.obj.extras.update({"instance_id": inst.instance_id, "gt_name": inst.gt_name, "frames_seen": inst.frames_seen, "num_voxels": len(p.ovoxel)})
    return preds


def _export(scene: SceneGraph, preds: list, config: RunConfig, cache: Path, tmp: Path):
    """Collision parts (mask-only bodies from the O-Voxels) and the URDF / MJCF / USD bundle,
    written straight into the run's (atomic) folder; returns (collision, valid)."""
    from funart.export.bundle import export_scene
    from funart.export.collision import CollisionConfig, decompose_scene
    from funart.pipeline.verification import voxels_of

    collision = decompose_scene(scene, CollisionConfig(max_convex_hull=config.max_coacd_hulls), cache_dir=cache / "coacd",
                                progress=config.progress, voxels=voxels_of(preds))
    return collision, export_scene(scene, collision, tmp, atomic=False, progress=config.progress).ok


def _check(scene: SceneGraph, collision, config: RunConfig, tmp: Path, preds: list, tsdf) -> tuple[dict[str, str], str]:
    """``verify`` with directions resolved, on the predicted parts' O-Voxel cells (the parts are
    masks; their meshes are the cells' surfaces), with the space the map never observed marked
    (``unobserved_of``); the sweep report and pictures under sim/."""
    from funart.pipeline.verification import unobserved_of, verify, voxels_of
    from funart.sim_check.report import write_report
    from funart.sim_check.runner import CheckConfig

    voxels = voxels_of(preds)
    found = verify(scene, collision, voxels=voxels, unknown=unobserved_of(preds, voxels, tsdf),
                   check=CheckConfig(resolve_direction=True, engine="cells"), progress=config.progress)
    write_report(found.report, scene, tmp / "sim")
    pictures = {
        f"{js.object}/{js.part}": f"pictures/{js.object}__{js.part}.png"
        for js in found.report.joints
        if (tmp / "sim" / "pictures" / f"{js.object}__{js.part}.png").is_file()
    }
    n_fie_skipped = sum(len(o.fie_skipped) for o in found.report.objects)
    return pictures, (f"{len(found.report.joints)} joints swept, {len(found.report.fie_joints)} jointed FIE joints swept "
                      f"({n_fie_skipped} not checked), {len(found.changes)} write-backs")


def print_summary(result: RunResult, echo: Callable[[str], None] = print) -> None:
    from funart.pipeline.report import headline

    echo(f"pipeline: {result.status}" + (f" ({result.error})" if result.error else ""))
    for r in result.stages:
        echo(f"  {r.name:9s} {r.status:8s} {r.seconds:7.2f} s  {r.detail}")
    echo(f"result: {headline(result.report['verdict'])}")
    rep = result.report.get("repair", {})
    echo(f"repair: {rep.get('repaired', 0)} of {rep.get('judged', 0)} predicted joints repaired" if rep.get("enabled") else "repair: off (turn it on with --repair)")
    if "scorecard" in result.report:
        from funart.pipeline.scorecard import scorecard_line

        echo(f"        {scorecard_line(result.report['scorecard'])}")
    echo(f"report: {result.report_html}")
