"""The data stages of ``funart train``: GT objects -> O-Voxel + labels + instances (``prepare``),
then frozen backbone features + the token selection (``features``).

Everything lands in the work folder, resumable (a finished object is skipped on a rerun)::

    <work>/ovox/<name>.ovoxel.npz / .labels.npz / .meta.json      prepare
    <work>/examples/<split>/<name>.npz                            features (funart.train.store)
    <work>/examples/<split>/<name>.sel.npz                        token selection (FPS order)
    <work>/examples/<split>/<name>.<backbone_id[:12]>.done        written last

The selection depends on the O-Voxel's dual vertices only, not on the backbone's weights, so a
selection made for N / L tokens is kept when features are redone; a larger N / L extends it.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from funart.errors import ConfigError, listed
from funart.fsio import atomic_write_text

log = logging.getLogger(__name__)


def shard(items: list, text: str) -> list:
    """"i/n" -> every n-th item from the i-th."""
    try:
        i, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise ConfigError(f"--shard {text!r}: expected I/N (integers, 0 <= I < N)") from None
    if not 0 <= i < n:
        raise ConfigError(f"--shard {text!r}: expected 0 <= I < N")
    return items[i::n]


def prepare_one(recipe, spec, out: Path) -> dict:
    """One spec's O-Voxel (object frame of the posed rest mesh), labels and instance targets."""
    from funart.fsio import write_npz
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel, transfer_labels
    from funart.ovoxel.format import write_ovoxel
    from funart.train.build import instances_from_labels
    from funart.train.sources import yaw_transform

    obj = recipe.source_of(spec).load(spec)
    if spec.scale != (1.0, 1.0, 1.0):
        from funart.train.augment import scale_object

        obj = scale_object(obj, spec.scale)
    T = yaw_transform(spec.yaw_quarters, spec.yaw_deg)
    mesh = obj.mesh_at().copy()
    mesh.apply_transform(T)
    ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=recipe.resolution))
    labels = transfer_labels(ov, obj, recipe.label_distance_voxels * ov.voxel_size_m, T_frame_obj=T)
    inst, part_inst, fie_inst = instances_from_labels(obj, labels.part, labels.fie, ov.canonical, T_frame_obj=T)
    write_ovoxel(out / f"{spec.name}.ovoxel.npz", ov)
    write_npz(out / f"{spec.name}.labels.npz", {
        "part": np.asarray(labels.part), "fie": np.asarray(labels.fie), "distance_m": np.asarray(labels.distance_m), "T": T,
        "part_instance": part_inst, "fie_instance": fie_inst,
        "classes": inst.classes, "labels": inst.labels, "axis": inst.axis, "origin": inst.origin, "limits": inst.limits,
    })
    fie_sizes = [int((np.asarray(labels.fie) == k).sum()) for k in range(len(obj.all_fies))]
    return {"name": spec.name, "voxels": len(ov), "instances": int(inst.num_instances), "fie_voxels": fie_sizes,
            "movable": int(sum(p.kind != "fixed" for p in obj.parts))}


def _prepare_spec(recipe, spec, out: Path, where: str) -> None:
    """One spec of ``prepare`` (skipped when an earlier run prepared it at the same scale)."""
    meta_path = out / f"{spec.name}.meta.json"
    if meta_path.is_file():
        done_scale = tuple(json.loads(meta_path.read_text()).get("scale", (1.0, 1.0, 1.0)))
        if done_scale != spec.scale:  # a stretched copy prepared with another number of copies
            raise ConfigError(f"{meta_path}: prepared with scale {done_scale}, this recipe wants {spec.scale} "
                              "(the copies' factors depend on the source's 'scaled'): remove the pm_*_a* files or keep it")
        return
    t = time.perf_counter()
    try:
        meta = prepare_one(recipe, spec, out)
    except Exception as exc:  # record and go on: one bad object must not stop the data build
        log.warning("prepare %s failed: %s", spec.name, exc)
        meta = {"name": spec.name, "failed": str(exc)}
    meta.update(asdict(spec), seconds=time.perf_counter() - t)
    meta_path.write_text(json.dumps(meta))
    log.info("%s %s: %s voxels, %.1f s", where, spec.name, meta.get("voxels"), meta["seconds"])


def prepare(recipe, work: Path, shard_text: str = "0/1", progress: bool = True) -> int:
    """``funart train prepare``: every spec of the recipe (this shard) not prepared yet; a bar
    steps once per spec on a terminal (``progress``)."""
    from funart.progress import progress_bar

    out = work / "ovox"
    out.mkdir(parents=True, exist_ok=True)
    specs = shard(recipe.specs(), shard_text)
    t0 = time.perf_counter()
    with progress_bar(len(specs), "prepare", progress) as advance:
        for k, spec in enumerate(specs):
            _prepare_spec(recipe, spec, out, f"[{k + 1}/{len(specs)}]")
            advance(spec.name)
    log.info("prepare done: %d specs in %.0f s", len(specs), time.perf_counter() - t0)
    return len(specs)


def model_config(preset: str = "cpu", overrides: dict | None = None):
    """The preset with ModelConfig field overrides (a stage's ``model`` table)."""
    import dataclasses

    from funart.model.config import ModelConfig, get_preset

    try:
        return get_preset(preset, **(overrides or {}))
    except TypeError as exc:
        raise ConfigError(f"model overrides: {exc} (fields: {listed([f.name for f in dataclasses.fields(ModelConfig)])})") from None


def selection_fits(path: Path, cfg) -> bool:
    """Whether the stored selection at ``path`` holds at least the preset's N / L tokens."""
    from funart.fsio import read_npz

    if not path.is_file():
        return False
    s = read_npz(path)
    return int(s["num_surface"].reshape(-1)[0]) >= cfg.num_surface_tokens and int(s["num_latent"].reshape(-1)[0]) >= cfg.num_latent_tokens


def write_selection(path: Path, ex, cfg) -> None:
    """The preset's FPS token selection of example ``ex`` (deterministic), stored at ``path``."""
    from funart.fsio import write_npz
    from funart.model.tokens import select_tokens

    sel = select_tokens(ex.tokens, cfg.num_surface_tokens, cfg.num_latent_tokens)
    write_npz(path, {"surface_index": sel.surface_index, "latent_index": sel.latent_index,
                     "num_surface": np.array(cfg.num_surface_tokens), "num_latent": np.array(cfg.num_latent_tokens)})


def _example(work: Path, spec_name: str, ov, feats, resolution: int):
    from funart.fsio import read_npz
    from funart.model.adapters import tokens_from_features
    from funart.model.targets import InstanceTargets
    from funart.train.data import TrainingExample

    lab = read_npz(work / "ovox" / f"{spec_name}.labels.npz")
    tokens = tokens_from_features(feats, ov.canonical, meta={"object": spec_name, "resolution": resolution})
    inst = InstanceTargets(lab["classes"], lab["labels"], lab["axis"].reshape(-1, 3), lab["origin"].reshape(-1, 3), lab["limits"].reshape(-1, 2))
    return TrainingExample(spec_name, tokens, lab["part_instance"], lab["fie_instance"], inst)


def load_backbone_for(recipe, model_overrides: dict | None = None):
    """The recipe's backbone (CPU) and preset (with overrides), checked against each other."""
    from funart.backbone import load_backbone

    bb = load_backbone(recipe.backbone, device="cpu")
    cfg = model_config(recipe.preset, model_overrides)
    if bb.f0_channels != cfg.f0_dim or bb.latent_channels != cfg.z_dim:
        raise ConfigError(f"backbone {recipe.backbone} gives F0 {bb.f0_channels} / Z {bb.latent_channels} channels, "
                          f"preset {cfg.name} expects {cfg.f0_dim} / {cfg.z_dim}")
    return bb, cfg


def _features_spec(work: Path, out: Path, spec, fx, bb, cfg, resolution: int, where: str) -> None:
    """One spec of ``features``: skipped when not prepared, or done with this backbone (then only
    a larger selection is written if the config asks for one)."""
    from funart.ovoxel.format import read_ovoxel
    from funart.train.store import read_example, write_example

    dst = out / spec.split / f"{spec.name}.npz"
    sel_path = out / spec.split / f"{spec.name}.sel.npz"
    if not (work / "ovox" / f"{spec.name}.meta.json").is_file() or not (work / "ovox" / f"{spec.name}.ovoxel.npz").is_file():
        return
    done = out / spec.split / f"{spec.name}.{bb.backbone_id[:12]}.done"
    if done.is_file():
        if not selection_fits(sel_path, cfg):  # features are current; only a larger N / L is asked for
            write_selection(sel_path, read_example(dst), cfg)
        return
    t = time.perf_counter()
    ov = read_ovoxel(work / "ovox" / f"{spec.name}.ovoxel.npz")
    ex = _example(work, spec.name, ov, fx(ov), resolution)
    write_example(dst, ex)
    t1 = time.perf_counter()
    if not selection_fits(sel_path, cfg):
        write_selection(sel_path, ex, cfg)
    done.write_text(bb.backbone_id)
    log.info("%s %s: features %.1f s, selection %.1f s", where, spec.name, t1 - t, time.perf_counter() - t1)


def features(recipe, work: Path, shard_text: str = "0/1", model_overrides: dict | None = None, progress: bool = True) -> int:
    """``funart train features``: examples (features + targets) and selections of prepared specs;
    a bar steps once per spec on a terminal (``progress``).

    model_overrides: ModelConfig fields (e.g. num_surface_tokens=2048 caches, or extends to,
    2048-token selections)."""
    from funart.backbone import FeatureExtractor
    from funart.progress import progress_bar

    out = work / "examples"
    synthetic = [s for s in recipe.sources if s.kind == "synthetic"]
    if synthetic and len(synthetic) == len(recipe.sources):  # no geometry: no backbone needed
        cfg = model_config(recipe.preset, model_overrides)
        for src in synthetic:
            _write_synthetic(src, out / src.split, cfg)
        return sum(s.count for s in synthetic)
    bb, cfg = load_backbone_for(recipe, model_overrides)
    for src in synthetic:
        _write_synthetic(src, out / src.split, cfg)
    fx = FeatureExtractor(bb)
    specs = shard(recipe.specs(), shard_text)
    t0 = time.perf_counter()
    with progress_bar(len(specs), "features", progress) as advance:
        for k, spec in enumerate(specs):
            _features_spec(work, out, spec, fx, bb, cfg, recipe.resolution, f"[{k + 1}/{len(specs)}]")
            advance(spec.name)
    log.info("features done: %d specs in %.0f s (backbone %s)", len(specs), time.perf_counter() - t0, bb.backbone_id[:12])
    out.mkdir(parents=True, exist_ok=True)
    # atomic: a work folder copied with hard links (cp -al) keeps its own backbone.json
    atomic_write_text(out / "backbone.json", json.dumps(bb.describe(), default=str))
    return len(specs)


def _write_synthetic(src, folder: Path, cfg) -> None:
    from funart.train.store import write_example

    for ex in src.examples(cfg):
        write_example(folder / f"{ex.name}.npz", ex)
        if not selection_fits(folder / f"{ex.name}.sel.npz", cfg):
            write_selection(folder / f"{ex.name}.sel.npz", ex, cfg)


def split_examples(work: Path, split: str) -> list:
    """The stored examples of one split folder (``<work>/examples/<split>``), by name."""
    from funart.train.store import read_example

    folder = work / "examples" / split
    return [read_example(p) for p in sorted(p for p in folder.glob("*.npz") if not p.name.endswith(".sel.npz"))]


def example_backbones(folder: Path) -> dict[str, list[str]]:
    """Backbone id prefix -> the examples of ``folder`` whose features it made (from the
    ``<name>.<backbone_id[:12]>.done`` markers; examples without one, e.g. synthetic, are left out)."""
    out: dict[str, list[str]] = {}
    for p in sorted(folder.glob("*.done")):
        name, _, tag = p.name[: -len(".done")].rpartition(".")
        out.setdefault(tag, []).append(name)
    return out


def check_one_backbone(work: Path, splits) -> str | None:
    """The one backbone (id prefix) that made every example of these split folders; a ConfigError
    naming the folder and both backbones when two made them (their features would mix silently)."""
    seen: dict[str, tuple[Path, str]] = {}
    for split in splits:
        folder = work / "examples" / split
        for tag, names in example_backbones(folder).items():
            if seen and tag not in seen:
                other, (where, example) = next(iter(seen.items()))
                raise ConfigError(f"{folder}: examples made by two backbones, {other} ({example} in {where}) and {tag} ({names[0]}); "
                                  "features of one backbone per work folder (rerun funart train features into a new work folder)")
            seen.setdefault(tag, (folder, names[0]))
    return next(iter(seen), None)
