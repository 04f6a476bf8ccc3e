"""The native SC-VAE's O-Voxel data: what is planned, how it is built, how it is read.

A data folder holds, per planned *unit* (one procedural object, one pose of a PartNet-Mobility
object, one virtual scan), its O-Voxels at every resolution of the config, and a unit record::

    <data>/r<R>/<split>/<item>.npz      funart.ovoxel.write_ovoxel, one per item and resolution
    <data>/units/<unit>.json            the unit's items (written last: the unit's done marker)
    <data>/manifest.json                config + every built item in plan order + failed units

A unit makes one item, except a scanned procedural scene (one item per object the map found).
Items carry what labels need later (``source``: the procedural category and seed or the
PartNet-Mobility id and folder; ``pose``: the joint values; ``T_frame_obj``: object frame -> the
O-Voxel's metric frame when the object is at rest, else None).

Units (``plan_units``; deterministic given the config, and each unit's randomness depends only
on its own key, so changing one count never changes another unit):

- procedural objects (``funart.procgen``), seeds from the funart-synth-train range: a share
  closed, the rest with each movable part opened at random (probability ``open_probability``),
  all at a random yaw; held out: closed upright objects and posed ones at seeds >= 2**31;
- PartNet-Mobility training objects (every id of ``partnet_dir`` except ``PM_HELDOUT_IDS``, and of
  ``partnet_extra_dir`` except the pm-extra-val ids), ``partnet_poses`` each: pose 0 closed, the
  others opened at random, all at a random yaw; held out: the pm-val objects, closed upright;
- virtual scans (:mod:`funart.backbone.vae_scans`): every PartNet-Mobility training object
  ``partnet_scans`` times, procedural scenes of the training scene range, and, held out, every
  pm-val object ``partnet_val_scans`` times.

Build order: the held-out sets first, then every training kind spread evenly over the build.

Building (:func:`build_dataset`) skips units already done, so an interrupted build resumes and a
larger config extends a folder; the manifest is rewritten every ``manifest_every_s`` so a
trainer can use a folder while it grows. A unit that raises a FunArtError is recorded under
``failed`` and retried by the next build.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from funart.backbone.vae_scans import ScanConfig, scan_procedural_scene, scan_single_object
from funart.errors import ConfigError, FunArtError, InputError, listed
from funart.fsio import atomic_write_text

log = logging.getLogger(__name__)

MANIFEST_VERSION = 2
SYNTH_TRAIN_SEEDS = 100_000  # the funart-synth-train object / scene seed range [0, 100000)
EVAL_SEED_BASE = 2**31  # held-out procedural seeds live above every training seed


@dataclass(frozen=True)
class DataConfig:
    """Which units a data folder holds (see the module docstring); counts may grow between builds."""

    resolutions: tuple[int, ...] = (64, 128)
    procgen_train: int = 600
    procgen_closed_fraction: float = 0.25
    procgen_eval: int = 24
    procgen_eval_posed: int = 24
    partnet_dir: str | None = None
    partnet_extra_dir: str | None = None
    partnet_poses: int = 4
    partnet_scans: int = 2
    partnet_val_scans: int = 1
    procgen_scan_scenes: int = 30
    procgen_scan_objects: int = 3
    open_probability: float = 0.5
    scan: ScanConfig = field(default_factory=ScanConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.resolutions or any(r < 16 or r % 16 for r in self.resolutions):
            raise ConfigError(f"DataConfig.resolutions: multiples of 16 expected, got {self.resolutions}")
        counts = ("procgen_train", "procgen_eval", "procgen_eval_posed", "partnet_poses", "partnet_scans",
                  "partnet_val_scans", "procgen_scan_scenes", "procgen_scan_objects")
        for name in counts:
            if getattr(self, name) < 0:
                raise ConfigError(f"DataConfig.{name}: expected >= 0, got {getattr(self, name)}")
        if not (0 <= self.procgen_closed_fraction <= 1 and 0 <= self.open_probability <= 1):
            raise ConfigError("DataConfig: procgen_closed_fraction and open_probability must lie in [0, 1]")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "DataConfig":
        d = dict(d)
        scan = ScanConfig.from_dict(d.pop("scan", {}))
        return cls(scan=scan, **{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


# -- planning -----------------------------------------------------------------------------------


def partnet_ids(root: Path) -> list[str]:
    index = Path(root) / "INDEX.tsv"
    if not index.is_file():
        raise InputError(f"PartNet-Mobility folder {root} has no INDEX.tsv")
    with open(index, newline="") as fh:
        return sorted(r["id"] for r in csv.DictReader(fh, delimiter="\t"))


def _unit(split: str, name: str, kind: str, group: str, key: list[int], **source) -> dict[str, Any]:
    return {"split": split, "name": name, "kind": kind, "group": group, "key": key, "source": source}


def plan_units(cfg: DataConfig) -> list[dict[str, Any]]:
    """Every unit of ``cfg`` in build order: the held-out sets (GT objects, then scans), then the
    training units with every kind spread evenly (procedural and PartNet-Mobility GT objects, their
    scans), so a folder whose build stopped half way holds half of each kind."""
    from funart.eval.splits import PM_EXTRA_HELDOUT_IDS, PM_HELDOUT_IDS
    from funart.procgen import CATEGORIES

    s = cfg.seed
    held_out: list[dict[str, Any]] = []
    for i in range(cfg.procgen_eval):
        cat = CATEGORIES[i % len(CATEGORIES)]
        held_out.append(_unit("eval", f"pg_eval_{i:04d}_{cat}", "procgen", "procgen", [s, 1, 0, i], category=cat,
                           seed=EVAL_SEED_BASE + s * 100_000 + i, posed=False, yaw=False))
    for i in range(cfg.procgen_eval_posed):
        cat = CATEGORIES[(i + 5) % len(CATEGORIES)]
        held_out.append(_unit("eval", f"pg_evalpose_{i:04d}_{cat}", "procgen", "procgen_posed", [s, 1, 1, i], category=cat,
                           seed=EVAL_SEED_BASE + s * 100_000 + 50_000 + i, posed=True, yaw=True))
    held = set(PM_HELDOUT_IDS)
    pm_train: list[tuple[str, str, str]] = []  # (id, folder, group)
    if cfg.partnet_dir is not None:
        for pid in partnet_ids(Path(cfg.partnet_dir)):
            folder = str(Path(cfg.partnet_dir) / pid)
            if pid in held:
                held_out.append(_unit("eval", f"pmval_{pid}", "partnet", "pm_val", [s, 2, int(pid)], pm_id=pid, folder=folder,
                                   posed=False, yaw=False))
            else:
                pm_train.append((pid, folder, "partnet"))
    if cfg.partnet_extra_dir is not None:
        extra_held = set(PM_EXTRA_HELDOUT_IDS)
        pm_train += [(pid, str(Path(cfg.partnet_extra_dir) / pid), "partnet_extra")
                     for pid in partnet_ids(Path(cfg.partnet_extra_dir)) if pid not in extra_held]
    seeds = np.random.default_rng([s, 3]).permutation(SYNTH_TRAIN_SEEDS)[: cfg.procgen_train]
    procgen = []
    for i, seed in enumerate(seeds):
        cat = CATEGORIES[i % len(CATEGORIES)]
        closed = np.random.default_rng([s, 4, i]).random() < cfg.procgen_closed_fraction
        procgen.append(_unit("train", f"pg_{i:05d}_{cat}", "procgen", "procgen", [s, 5, i], category=cat, seed=int(seed),
                             posed=not closed, yaw=True))
    poses = [_unit("train", f"pm_{pid}_p{p}", "partnet", group, [s, 6, int(pid), p], pm_id=pid, folder=folder,
                   posed=p > 0, yaw=True) for p in range(cfg.partnet_poses) for pid, folder, group in pm_train]
    if cfg.partnet_dir is not None:
        for pid in sorted(held):
            if (Path(cfg.partnet_dir) / pid).is_dir():
                for k in range(cfg.partnet_val_scans):
                    held_out.append(_unit("eval", f"scanval_pm_{pid}_{k}", "scan_object", "pm_val_scan", [s, 7, int(pid), k],
                                          pm_id=pid, folder=str(Path(cfg.partnet_dir) / pid)))
    # every object's first scan before any second one
    pm_scans = [_unit("train", f"scan_pm_{pid}_{k}", "scan_object", f"scan_{group}", [s, 8, int(pid), k], pm_id=pid, folder=folder)
                for k in range(cfg.partnet_scans) for pid, folder, group in pm_train]
    pg_scans = [_unit("train", f"scan_pg_s{seed}", "scan_scene", "scan_procgen", [s, 9, i], seed=int(seed),
                      n_objects=cfg.procgen_scan_objects)
                for i, seed in enumerate(_train_scene_seeds(cfg.procgen_scan_scenes, s) if cfg.procgen_scan_scenes else [])]
    return held_out + interleave(interleave(procgen, poses), interleave(pm_scans, pg_scans))


def interleave(a: list, b: list) -> list:
    """``a`` and ``b`` merged with each list's order kept and both spread evenly (a build that
    stops half way has half of each)."""
    n, m = len(a), len(b)
    keyed = [((i + 0.5) / n, 0, i) for i in range(n)] + [((j + 0.5) / m, 1, j) for j in range(m)]
    return [(a if which == 0 else b)[k] for _, which, k in sorted(keyed)]


def _train_scene_seeds(n: int, seed: int) -> list[int]:
    """``n`` scene seeds of the funart-synth-train range, never a val / test scene."""
    from funart.eval.splits import load_split

    held = {int(sc.seed) for name in ("funart-synth-val", "funart-synth-test") for sc in load_split(name).scenes
            if sc.source == "procgen-scene"}
    rng = np.random.default_rng([seed, 10])
    out: list[int] = []
    for cand in rng.permutation(SYNTH_TRAIN_SEEDS):
        if int(cand) not in held:
            out.append(int(cand))
            if len(out) == n:
                break
    return out


# -- building -----------------------------------------------------------------------------------


def _random_pose(obj, rng: np.random.Generator, open_probability: float) -> dict[str, float]:
    q: dict[str, float] = {}
    for part in obj.movable_parts:
        j = part.joint
        if rng.random() >= open_probability:
            continue
        if j.type == "continuous" or j.lower is None or j.upper is None:
            q[part.name] = float(rng.uniform(-math.pi, math.pi))
        else:
            q[part.name] = float(rng.uniform(j.lower, j.upper))
    return q


def _load_object(source: dict[str, Any]):
    if "pm_id" in source:
        from funart.datasets.partnet_mobility import load_partnet_mobility

        return load_partnet_mobility(Path(source["folder"]))
    from funart.procgen import generate_object

    return generate_object(source["category"], int(source["seed"]))


def _mesh_item(unit: dict[str, Any], cfg: DataConfig) -> tuple[dict[str, Any], dict[int, Any]]:
    """A GT-mesh unit: the object, posed / yawed as planned, converted at every resolution."""
    from funart.geometry import make_transform, rotation_about_axis
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel

    src = unit["source"]
    obj = _load_object(src)
    rng = np.random.default_rng(unit["key"])
    q = _random_pose(obj, rng, cfg.open_probability) if src["posed"] else {}
    mesh = obj.mesh_at(q)
    T = np.eye(4)
    if src["yaw"]:
        T = make_transform(rotation_about_axis(np.array([0.0, 0.0, 1.0]), float(rng.uniform(0, 2 * math.pi))))
        mesh.apply_transform(T)
    ovs = {R: mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=R)) for R in cfg.resolutions}
    item = {"pose": q, "T_frame_obj": T.tolist() if not q else None, "category": obj.category}
    return item, ovs


def _build_unit(unit: dict[str, Any], cfg: DataConfig) -> list[tuple[dict[str, Any], dict[int, Any]]]:
    """[(item fields, {R: OVoxel})] of one unit."""
    res = tuple(cfg.resolutions)
    if unit["kind"] in ("procgen", "partnet"):
        return [_mesh_item(unit, cfg)]
    if unit["kind"] == "scan_object":
        obj = _load_object(unit["source"])
        rec = scan_single_object(obj, unit["name"], unit["key"], res, cfg.scan)
        return [({"pose": {}, "T_frame_obj": rec["T_world_obj"], "category": obj.category, "scan": rec["scan"]}, rec["ovoxels"])]
    if unit["kind"] == "scan_scene":
        src = unit["source"]
        found = scan_procedural_scene(src["seed"], src["n_objects"], unit["key"], res, cfg.scan)
        return [({"suffix": k, "pose": {}, "T_frame_obj": r["T_world_obj"], "category": r["scan"]["category"],
                  "scan": r["scan"]}, r["ovoxels"]) for k, r in sorted(found.items())]
    raise ConfigError(f"data unit {unit['name']}: unknown kind {unit['kind']!r}")


def _item_files(split: str, name: str, resolutions: Iterable[int]) -> dict[str, str]:
    return {str(R): f"r{R}/{split}/{name}.npz" for R in resolutions}


def _run_unit(out: Path, unit: dict[str, Any], cfg: DataConfig) -> list[dict[str, Any]]:
    from funart.ovoxel import write_ovoxel

    t0 = time.perf_counter()
    items = []
    for fields, ovs in _build_unit(unit, cfg):
        suffix = fields.pop("suffix", None)
        name = f"{unit['name']}_{suffix}" if suffix else unit["name"]
        files = _item_files(unit["split"], name, cfg.resolutions)
        for R, ov in ovs.items():
            write_ovoxel(out / files[str(R)], ov)
        items.append({"split": unit["split"], "name": name, "unit": unit["name"], "kind": unit["kind"], "group": unit["group"],
                      "source": unit["source"], "files": files, "voxels": {str(R): int(len(ov.coords)) for R, ov in ovs.items()},
                      **fields})
    record = {"unit": unit["name"], "items": items, "seconds": round(time.perf_counter() - t0, 2)}
    atomic_write_text(out / "units" / f"{unit['name']}.json", json.dumps(record, sort_keys=True) + "\n")
    return items


def _unit_done(out: Path, unit: dict[str, Any], cfg: DataConfig) -> list[dict[str, Any]] | None:
    p = out / "units" / f"{unit['name']}.json"
    if not p.is_file():
        return None
    try:
        items = json.loads(p.read_text())["items"]
    except (OSError, ValueError, KeyError):
        return None
    for it in items:
        if any(str(R) not in it["files"] or not (out / it["files"][str(R)]).is_file() for R in cfg.resolutions):
            return None
    return items


def build_dataset(
    out_dir: str | os.PathLike, cfg: DataConfig, progress: Callable[[int, int], None] | None = None,
    manifest_every_s: float = 60.0, kinds: tuple[str, ...] | None = None,
) -> dict:
    """Build every planned unit not yet done (``kinds``: only units of these kinds this time);
    returns the manifest (also written as manifest.json, and every ``manifest_every_s``)."""
    out = Path(out_dir)
    units = plan_units(cfg)
    done: dict[str, list[dict[str, Any]]] = {}
    failed: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    last = t0
    for unit in units:  # what earlier builds made is listed from the first manifest on
        items = _unit_done(out, unit, cfg)
        if items is not None:
            done[unit["name"]] = items
    _write_manifest(out, cfg, units, done, failed, 0.0)
    for n, unit in enumerate(units):
        items = done.get(unit["name"])
        if items is None and (kinds is None or unit["kind"] in kinds):
            try:
                items = _run_unit(out, unit, cfg)
            except FunArtError as exc:
                log.warning("data unit %s failed: %s", unit["name"], exc)
                failed.append({"unit": unit["name"], "kind": unit["kind"], "error": str(exc)})
        if items is not None:
            done[unit["name"]] = items
        if progress is not None:
            progress(n + 1, len(units))
        if time.perf_counter() - last > manifest_every_s:
            _write_manifest(out, cfg, units, done, failed, time.perf_counter() - t0)
            last = time.perf_counter()
    return _write_manifest(out, cfg, units, done, failed, time.perf_counter() - t0)


def _write_manifest(out: Path, cfg: DataConfig, units, done, failed, seconds: float) -> dict:
    items = [it for u in units for it in done.get(u["name"], [])]
    pending = [u["name"] for u in units if u["name"] not in done]
    manifest = {"version": MANIFEST_VERSION, "config": cfg.to_dict(), "items": items, "failed": failed,
                "pending_units": len(pending), "build_seconds": round(seconds, 1)}
    atomic_write_text(out / "manifest.json", json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


# -- reading ------------------------------------------------------------------------------------


def read_manifest(data_dir: str | os.PathLike) -> dict:
    p = Path(data_dir) / "manifest.json"
    try:
        m = json.loads(p.read_text())
    except FileNotFoundError as exc:
        raise InputError(f"SC-VAE data {data_dir}: no manifest.json (build it with funart backbone data)") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"SC-VAE data {p}: not valid JSON ({exc})") from exc
    if m.get("version") != MANIFEST_VERSION:
        raise InputError(f"SC-VAE data {p}: manifest version {m.get('version')}, expected {MANIFEST_VERSION} (rebuild it)")
    return m


def split_items(data_dir: str | os.PathLike, split: str, groups: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """The manifest's items of ``split`` (optionally only ``groups``), in manifest order."""
    want = set(groups) if groups is not None else None
    items = [it for it in read_manifest(data_dir)["items"] if it["split"] == split and (want is None or it["group"] in want)]
    if not items:
        raise InputError(f"SC-VAE data {data_dir}: no '{split}' items{f' in groups {listed(sorted(want))}' if want else ''}")
    return items


def item_path(data_dir: str | os.PathLike, item: dict[str, Any], resolution: int) -> Path:
    try:
        return Path(data_dir) / item["files"][str(resolution)]
    except KeyError:
        raise InputError(f"SC-VAE data {data_dir}: item {item['name']} has no R = {resolution} file "
                         f"(has {listed(sorted(item['files']))})") from None


def load_ovoxel(path: str | os.PathLike):
    from funart.ovoxel import read_ovoxel

    return read_ovoxel(path)
