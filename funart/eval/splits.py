"""Fixed, versioned benchmark splits: which objects and scenes every accuracy number is measured on.

A split is a JSON file under ``benchmarks/splits/`` (committed) listing its items by seed or id,
never their geometry: ``load_split(name)`` re-creates every item deterministically
(``funart.procgen.generate_object(category, seed)``, ``generate_scene(seed, n_objects)``, the
PartNet-Mobility importer), so the same split file gives the same objects byte for byte.

Splits (see ``SPLIT_DEFINITIONS``; ``python -m funart.eval.splits --write benchmarks/splits``
regenerates the files, and a test checks the committed files equal the definitions):

- ``funart-synth-train``: seed RANGES only (procedural objects of every category, seeds
  [0, 100000); scenes [0, 100000)); the training code draws from them in order.
- ``funart-synth-val`` / ``funart-synth-test``: 2 objects per category (GT-object setting, 38
  objects) and 5 composed scenes (end-to-end setting: generated, captured virtually,
  reconstructed), at seeds far from the training range.
- ``pm-dev``: the 59 shared PartNet-Mobility objects (GT-object setting) and a fixed subset of
  them, each placed against a wall of a small room and captured virtually (scanned setting).
- ``pm-val``: the 15 of them held out of every network trained here (``PM_HELDOUT_IDS``: the
  native SC-VAE's and the predictor's validation objects), GT objects + one scanned room per
  category: the PartNet-Mobility numbers of a trained model belong on this split, not on pm-dev.
- ``articulate3d:<root>``: not a file. Real Articulate3D scans (``funart.datasets.articulate3d``)
  whose scan ids are the folders of ``<root>/scans`` (or ``<root>``); see :class:`SceneItem`.

Every file carries ``version`` (bumped whenever its items change) and ``fingerprint`` (sha256 of
its canonical content); a file edited without refreshing the fingerprint, or one made with
another procedural-generator version than the installed one, is rejected: its numbers would not
be comparable. ``--smoke`` selects each split's small ``smoke`` subset (a few objects, one small
scene with a short capture) for CI and tests.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import os
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from funart.errors import ConfigError, InputError
from funart.fsio import atomic_write_text

log = logging.getLogger(__name__)

SPLIT_SCHEMA = "funart.split"
SPLIT_SCHEMA_VERSION = 1
REPO_ROOT = Path(__file__).resolve().parents[2]
SPLITS_DIR = Path(os.environ.get("FUNART_SPLITS_DIR", REPO_ROOT / "benchmarks" / "splits"))
PARTNET_DIR = Path(os.environ.get("FUNART_PARTNET_DIR", REPO_ROOT.parent / "shared" / "data" / "partnet-mobility"))
ARTICULATE3D_PREFIX = "articulate3d:"

ObjectSource = Literal["procgen", "partnet-mobility"]
SceneSource = Literal["procgen-scene", "pm-room", "articulate3d"]
Setting = Literal["gt-objects", "reconstructed"]
SETTINGS: tuple[str, ...] = ("gt-objects", "reconstructed")


# ------------------------------------------------------------------------------------------------
# items
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ObjectItem:
    """One object of the GT-object setting. ``id`` is also the object's name."""

    id: str
    source: ObjectSource
    category: str
    seed: int | None = None
    """procgen: the ``generate_object`` seed."""
    pm_id: str | None = None
    """partnet-mobility: the object id (a row of INDEX.tsv)."""


@dataclass(frozen=True)
class CaptureSpec:
    """The virtual capture of a scene (``funart.capture.CaptureConfig``; seed = the item's)."""

    frames: int = 40
    width: int = 320
    height: int = 240

    def __post_init__(self) -> None:
        for name in ("frames", "width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"CaptureSpec.{name}: expected a positive integer, got {v!r}")


@dataclass(frozen=True)
class SceneItem:
    """One scene of the end-to-end (reconstructed) setting.

    procgen-scene: ``generate_scene(seed, n_objects)``; pm-room: PartNet-Mobility object ``pm_id``
    against the north wall of a small room; both are captured with ``capture`` (seed = ``seed``).
    articulate3d: ``path`` is the scan's annotation folder (``read_articulate3d_scene``); the
    method needs a posed RGB-D sequence of the scan in the funart-rgbd layout at ``path/rgbd``
    (e.g. converted from the ScanNet++ iPhone stream, in the scan's frame): see
    ``articulate3d_sequence``.
    """

    id: str
    source: SceneSource
    seed: int = 0
    n_objects: int | None = None
    pm_id: str | None = None
    path: str | None = None
    capture: CaptureSpec = field(default_factory=CaptureSpec)


@dataclass(frozen=True)
class SeedRange:
    """Half-open seed range [start, stop) of a training split."""

    start: int
    stop: int

    def __post_init__(self) -> None:
        if not 0 <= self.start < self.stop:
            raise ConfigError(f"SeedRange: expected 0 <= start < stop, got [{self.start}, {self.stop})")

    def __contains__(self, seed: int) -> bool:
        return self.start <= seed < self.stop


# ------------------------------------------------------------------------------------------------
# the split
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Split:
    """A loaded split (items only; geometry is made on demand by the ``materialise`` methods)."""

    name: str
    version: int
    description: str
    objects: tuple[ObjectItem, ...] = ()
    scenes: tuple[SceneItem, ...] = ()
    object_seeds: SeedRange | None = None
    """training splits: objects are drawn from this range (every category)."""
    scene_seeds: SeedRange | None = None
    categories: tuple[str, ...] = ()
    fingerprint: str = ""
    smoke: bool = False
    path: str | None = None
    partnet_dir: str | None = None

    @property
    def label(self) -> str:
        return f"{self.name}@v{self.version}" + (" (smoke)" if self.smoke else "")

    def describe(self) -> dict[str, Any]:
        """A JSON-able summary for reports (name, version, fingerprint, item counts)."""
        return {
            "name": self.name, "version": self.version, "fingerprint": self.fingerprint, "smoke": self.smoke,
            "num_objects": len(self.objects), "num_scenes": len(self.scenes), "path": self.path,
        }

    # -- GT-object setting ------------------------------------------------------------------------
    def materialise_object(self, item: ObjectItem):
        """The ground-truth ArticulatedObject of ``item`` (object frame, at rest)."""
        if item.source == "procgen":
            from funart.procgen import generate_object

            return generate_object(item.category, int(item.seed), name=item.id)
        if item.source == "partnet-mobility":
            from funart.datasets.partnet_mobility import load_partnet_mobility

            folder, entry = self._pm_entry(item.pm_id)
            return load_partnet_mobility(folder, name=item.id, category=entry.category, subcategory=entry.subcategory)
        raise InputError(f"split {self.name}: object {item.id}: unknown source {item.source!r}")

    def iter_objects(self) -> Iterator[tuple[ObjectItem, Any]]:
        for item in self.objects:
            yield item, self.materialise_object(item)

    # -- reconstructed setting --------------------------------------------------------------------
    def materialise_scene(self, item: SceneItem):
        """The ground-truth SceneGraph of ``item`` (world frame); articulate3d items have none (None)."""
        if item.source == "procgen-scene":
            from funart.procgen import generate_scene

            return generate_scene(int(item.seed), n_objects=item.n_objects)
        if item.source == "pm-room":
            obj = self.materialise_object(ObjectItem(f"pm_{item.pm_id}", "partnet-mobility", "object", pm_id=item.pm_id))
            return pm_room_scene(obj, item.id)
        if item.source == "articulate3d":
            return None
        raise InputError(f"split {self.name}: scene {item.id}: unknown source {item.source!r}")

    def capture_config(self, item: SceneItem):
        from funart.capture import CaptureConfig

        c = item.capture
        return CaptureConfig(frames=c.frames, width=c.width, height=c.height, seed=int(item.seed))

    def sequence(self, item: SceneItem, cache_dir: str | Path) -> Path:
        """The item's posed RGB-D sequence folder: captured into ``cache_dir`` (reused when the
        same item and capture were captured before), or the Articulate3D scan's ``rgbd/``."""
        if item.source == "articulate3d":
            return articulate3d_sequence(item)
        from funart.capture import capture_to_disk

        key = hashlib.sha256(json.dumps([self.name, self.fingerprint, asdict(item)], sort_keys=True).encode()).hexdigest()[:12]
        out = Path(cache_dir) / f"{item.id}_{key}"
        if not (out / "sequence.json").is_file():
            scene = self.materialise_scene(item)
            capture_to_disk(scene, out, self.capture_config(item))
        return out

    # -- training ---------------------------------------------------------------------------------
    def train_objects(self, n: int, offset: int = 0, categories: tuple[str, ...] | None = None) -> list:
        """``n`` objects of a training split: categories cycled, seeds start + offset + i // C."""
        if self.object_seeds is None:
            raise ConfigError(f"split {self.name}: has no object seed range (not a training split)")
        from funart.procgen import generate_object

        cats = tuple(categories or self.categories)
        out = []
        for i in range(n):
            cat = cats[i % len(cats)]
            seed = self.object_seeds.start + offset + i // len(cats)
            if seed not in self.object_seeds:
                raise ConfigError(f"split {self.name}: seed {seed} beyond the object seed range [{self.object_seeds.start}, {self.object_seeds.stop})")
            out.append(generate_object(cat, seed, name=f"{cat}_s{seed}"))
        return out

    def _pm_entry(self, pm_id: str | None):
        root = Path(self.partnet_dir or PARTNET_DIR)
        if not (root / "INDEX.tsv").is_file():
            raise InputError(
                f"split {self.name}: PartNet-Mobility data not found at {root} (expected INDEX.tsv; set FUNART_PARTNET_DIR)"
            )
        from funart.datasets.partnet_mobility import read_index

        for entry in read_index(root):
            if entry.id == str(pm_id):
                folder = root / entry.id
                return (folder if folder.is_dir() else root / entry.source_folder), entry
        raise InputError(f"split {self.name}: PartNet-Mobility object {pm_id!r} is not listed in {root / 'INDEX.tsv'}")


def pm_room_scene(obj, name: str, margin_m: float = 1.2, gap_m: float = 0.02):
    """A small room with ``obj`` centred against its north wall, front facing into the room."""
    from funart.geometry import make_transform
    from funart.scene import Room, SceneGraph

    lo, hi = obj.bounds()
    w, d, h = hi - lo
    sx = float(np.ceil(max(2.5, w + 2 * margin_m) * 10) / 10)
    sy = float(np.ceil(max(2.5, d + 2 * margin_m + 0.6) * 10) / 10)
    room = Room(sx, sy, float(max(2.6, np.ceil((h + 0.6) * 10) / 10)))
    obj.T_world_obj = make_transform(translation=(sx / 2, sy - hi[1] - gap_m, -lo[2]))
    return SceneGraph(name, [obj], room=room, source={"split_scene": "pm-room", "object": obj.name})


def articulate3d_sequence(item: SceneItem) -> Path:
    """The RGB-D sequence of an Articulate3D scan: ``<scan>/rgbd`` in the funart-rgbd layout."""
    seq = Path(str(item.path)) / "rgbd"
    if not (seq / "sequence.json").is_file():
        raise InputError(
            f"Articulate3D scan {item.id}: no posed RGB-D sequence at {seq} (expected the funart-rgbd layout, see "
            "funart.datasets.rgbd: sequence.json, color/, depth/, poses/ in the scan's frame, e.g. converted from the "
            "ScanNet++ iPhone stream). The end-to-end methods reconstruct the scene from it; scoring uses the scan's points."
        )
    return seq


# ------------------------------------------------------------------------------------------------
# definitions (what the committed files contain)
# ------------------------------------------------------------------------------------------------
def _procgen_versions() -> dict[str, int]:
    from funart.procgen.composer import SCENE_VERSION
    from funart.procgen.generate import GENERATOR_VERSION

    return {"procgen_object": GENERATOR_VERSION, "procgen_scene": SCENE_VERSION}


def _synth(name: str, version: int, object_seeds: tuple[int, ...], scene_seeds: tuple[int, ...], description: str) -> dict:
    from funart.procgen import CATEGORIES

    objects = [ObjectItem(f"{c}_s{s}", "procgen", c, seed=s) for c in CATEGORIES for s in object_seeds]
    capture = CaptureSpec(40, 320, 240)
    scenes = [SceneItem(f"scene_s{s}", "procgen-scene", seed=s, n_objects=4, capture=capture) for s in scene_seeds]
    smoke_objects = [ObjectItem(f"{c}_s{object_seeds[0]}", "procgen", c, seed=object_seeds[0]) for c in ("base_cabinet", "drawer_chest", "microwave")]
    smoke_scenes = [SceneItem(f"scene_s{scene_seeds[0]}_n1", "procgen-scene", seed=scene_seeds[0], n_objects=1, capture=CaptureSpec(12, 160, 120))]
    return {
        "name": name, "version": version, "description": description, "generator": _procgen_versions(),
        "objects": [asdict(o) for o in objects], "scenes": [asdict(s) for s in scenes],
        "smoke": {"objects": [asdict(o) for o in smoke_objects], "scenes": [asdict(s) for s in smoke_scenes]},
    }


def _synth_train() -> dict:
    from funart.procgen import CATEGORIES

    return {
        "name": "funart-synth-train", "version": 1, "generator": _procgen_versions(),
        "description": "FunArt-Synth training range: procedural objects of every category and composed scenes, seeds [0, 100000).",
        "categories": list(CATEGORIES), "object_seeds": [0, 100000], "scene_seeds": [0, 100000],
        "smoke": {"object_seeds": [0, 100000], "scene_seeds": [0, 100000]},
    }


def _pm_dev(root: Path) -> dict:
    """pm-dev from the shared INDEX.tsv: all objects (GT-object setting) + a scanned subset."""
    from funart.datasets.partnet_mobility import category_label, read_index

    entries = read_index(root)
    objects = [ObjectItem(f"pm_{e.id}", "partnet-mobility", category_label(e.category), pm_id=e.id) for e in entries]
    by_cat: dict[str, list[str]] = {}
    for e in entries:
        by_cat.setdefault(e.category, []).append(e.id)
    # the scanned subset: the first object of every category, plus a second of the two largest
    scanned = [ids[0] for _, ids in sorted(by_cat.items())]
    scanned += [ids[1] for cat, ids in sorted(by_cat.items(), key=lambda kv: -len(kv[1]))[:2] if len(ids) > 1]
    capture = CaptureSpec(30, 320, 240)
    scenes = [SceneItem(f"pm_room_{i}", "pm-room", seed=k, pm_id=i, capture=capture) for k, i in enumerate(scanned)]
    smoke_ids = [by_cat[c][0] for c in ("StorageFurniture", "Microwave") if c in by_cat]
    return {
        "name": "pm-dev", "version": 1, "generator": {},
        "description": "PartNet-Mobility development objects (59 shared ids): GT objects, and a subset scanned in a small room.",
        "objects": [asdict(o) for o in objects], "scenes": [asdict(s) for s in scenes],
        "smoke": {
            "objects": [asdict(o) for o in objects if o.pm_id in smoke_ids],
            "scenes": [asdict(replace(scenes[0], id=f"pm_room_{smoke_ids[0]}_smoke", pm_id=smoke_ids[0], capture=CaptureSpec(12, 160, 120)))],
        },
    }


# The PartNet-Mobility objects held out of every network trained here (the native SC-VAE's eval
# split and the predictor's validation set): pm-val scores models on them; training code must
# exclude them (the training recipes name this list as "pm-val").
PM_HELDOUT_IDS = ("101917", "44781", "41085", "101924", "10905", "46481", "22339", "7167", "11709", "7263",
                  "102044", "1280", "49182", "41004", "23372")


def _pm_val(root: Path) -> dict:
    """pm-val: the held-out PartNet-Mobility objects (GT objects) + one scanned room per category."""
    content = _pm_dev(root)
    held = set(PM_HELDOUT_IDS)
    objects = [o for o in content["objects"] if o["pm_id"] in held]
    firsts: dict[str, str] = {}
    for o in objects:
        firsts.setdefault(o["category"], o["pm_id"])
    capture = CaptureSpec(30, 320, 240)
    scenes = [SceneItem(f"pm_room_{i}", "pm-room", seed=k, pm_id=i, capture=capture) for k, i in enumerate(sorted(firsts.values()))]
    smoke = [o for o in objects if o["pm_id"] in ("7167", "44781")]
    return {
        "name": "pm-val", "version": 1, "generator": {},
        "description": "PartNet-Mobility held-out objects (15 ids no network here trains on): GT objects, and one per category scanned in a small room.",
        "objects": objects, "scenes": [asdict(sc) for sc in scenes],
        "smoke": {"objects": smoke, "scenes": [asdict(replace(scenes[0], id=f"{scenes[0].id}_smoke", capture=CaptureSpec(12, 160, 120)))]},
    }


def split_definitions(partnet_dir: str | Path | None = None) -> dict[str, dict]:
    """Every split's file content (without fingerprint), from code."""
    defs = {
        "funart-synth-train": _synth_train(),
        "funart-synth-val": _synth("funart-synth-val", 1, (100000, 100001), tuple(range(200000, 200005)),
                                   "FunArt-Synth validation: 2 procedural objects per category (GT objects) and 5 composed scenes of 4 objects (captured + reconstructed)."),
        "funart-synth-test": _synth("funart-synth-test", 1, (300000, 300001), tuple(range(400000, 400005)),
                                    "FunArt-Synth test: 2 procedural objects per category and 5 composed scenes of 4 objects; held out."),
    }
    root = Path(partnet_dir or PARTNET_DIR)
    if (root / "INDEX.tsv").is_file():
        defs["pm-dev"] = _pm_dev(root)
        defs["pm-val"] = _pm_val(root)
    return defs


def fingerprint(content: dict) -> str:
    """sha256 of the canonical JSON of a split file's content (the ``fingerprint`` key excluded)."""
    body = {k: v for k, v in content.items() if k != "fingerprint"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def split_file_text(content: dict) -> str:
    full = {"schema": SPLIT_SCHEMA, "schema_version": SPLIT_SCHEMA_VERSION, **content}
    full["fingerprint"] = fingerprint(full)
    return json.dumps(full, indent=1) + "\n"


def write_split_files(folder: str | Path = SPLITS_DIR, partnet_dir: str | Path | None = None) -> list[Path]:
    """(Re)write every split file from ``split_definitions`` (atomic); returns the paths."""
    out = []
    for name, content in split_definitions(partnet_dir).items():
        path = Path(folder) / f"{name}.json"
        atomic_write_text(path, split_file_text(content))
        out.append(path)
    return out


# ------------------------------------------------------------------------------------------------
# loading
# ------------------------------------------------------------------------------------------------
def available_splits(folder: str | Path = SPLITS_DIR) -> list[str]:
    return sorted(p.stem for p in Path(folder).glob("*.json"))


def _items(data: list, cls, where: str) -> tuple:
    out = []
    for i, d in enumerate(data):
        if not isinstance(d, dict):
            raise InputError(f"{where}[{i}]: expected an object, got {type(d).__name__}")
        d = dict(d)
        if cls is SceneItem and isinstance(d.get("capture"), dict):
            d["capture"] = CaptureSpec(**d["capture"])
        try:
            out.append(cls(**d))
        except (TypeError, ConfigError) as exc:
            raise InputError(f"{where}[{i}]: {exc}") from None
    ids = [o.id for o in out]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise InputError(f"{where}: duplicate ids {dup}")
    return tuple(out)


def _seed_range(value, where: str) -> SeedRange | None:
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 2:
        raise InputError(f"{where}: expected [start, stop], got {value!r}")
    try:
        return SeedRange(int(value[0]), int(value[1]))
    except ConfigError as exc:
        raise InputError(f"{where}: {exc}") from None


def read_split(path: str | Path, smoke: bool = False, check_generator: bool = True) -> Split:
    """Read and verify one split file (schema, fingerprint, generator versions)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: cannot read split JSON: {exc}") from None
    if data.get("schema") != SPLIT_SCHEMA or data.get("schema_version") != SPLIT_SCHEMA_VERSION:
        raise InputError(f"{path}: schema {data.get('schema')!r} v{data.get('schema_version')!r}, expected {SPLIT_SCHEMA!r} v{SPLIT_SCHEMA_VERSION}")
    for key in ("name", "version", "fingerprint"):
        if key not in data:
            raise InputError(f"{path}: missing field {key!r}")
    if fingerprint(data) != data["fingerprint"]:
        raise InputError(
            f"{path}: fingerprint mismatch: the file was edited without refreshing it. Change the definition in "
            "funart/eval/splits.py, bump its version and run `python -m funart.eval.splits --write benchmarks/splits`"
        )
    gen = data.get("generator") or {}
    if check_generator and gen:
        now = _procgen_versions()
        bad = {k: (v, now.get(k)) for k, v in gen.items() if now.get(k) != v}
        if bad:
            raise InputError(f"{path}: made with procedural generator versions {gen}, installed {now}: items would differ ({bad})")
    section = data.get("smoke", {}) if smoke else data
    if smoke and not section:
        raise InputError(f"{path}: split {data['name']!r} has no smoke subset")
    return Split(
        name=str(data["name"]),
        version=int(data["version"]),
        description=str(data.get("description", "")),
        objects=_items(section.get("objects", []), ObjectItem, f"{path}: objects"),
        scenes=_items(section.get("scenes", []), SceneItem, f"{path}: scenes"),
        object_seeds=_seed_range(section.get("object_seeds"), f"{path}: object_seeds"),
        scene_seeds=_seed_range(section.get("scene_seeds"), f"{path}: scene_seeds"),
        categories=tuple(data.get("categories", ())),
        fingerprint=str(data["fingerprint"]),
        smoke=smoke,
        path=str(path),
    )


def articulate3d_split(root: str | Path, smoke: bool = False) -> Split:
    """A split over the scans of an Articulate3D root (``<root>/scans/<id>/`` or ``<root>/<id>/``)."""
    root = Path(root)
    scans = root / "scans" if (root / "scans").is_dir() else root
    if not scans.is_dir():
        raise InputError(f"articulate3d split: {root} is not a folder")
    ids = sorted(p.name for p in scans.iterdir() if p.is_dir())
    if not ids:
        raise InputError(f"articulate3d split: no scan folders in {scans}")
    if smoke:
        ids = ids[:1]
    items = tuple(SceneItem(i, "articulate3d", path=str(scans / i)) for i in ids)
    fp = hashlib.sha256(json.dumps([str(scans), ids]).encode()).hexdigest()
    return Split(f"articulate3d:{root}", 1, f"Articulate3D scans under {scans}", scenes=items, fingerprint=fp, smoke=smoke, path=str(scans))


def load_split(name: str, smoke: bool = False, folder: str | Path | None = None, partnet_dir: str | Path | None = None) -> Split:
    """A split by name (``benchmarks/splits/<name>.json``), file path, or ``articulate3d:<root>``."""
    if name.startswith(ARTICULATE3D_PREFIX):
        return articulate3d_split(name[len(ARTICULATE3D_PREFIX):], smoke)
    folder = Path(folder or SPLITS_DIR)
    path = Path(name) if name.endswith(".json") else folder / f"{name}.json"
    if not path.is_file():
        raise InputError(f"unknown split {name!r}: {path} not found. Available in {folder}: {available_splits(folder)} (or articulate3d:<root>)")
    split = read_split(path, smoke)
    return replace(split, partnet_dir=str(partnet_dir)) if partnet_dir else split


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m funart.eval.splits", description="Write or list the benchmark split files.")
    ap.add_argument("--write", type=Path, metavar="DIR", help="(re)write every split file into DIR")
    ap.add_argument("--partnet-dir", type=Path, default=None, help=f"PartNet-Mobility root for pm-dev (default {PARTNET_DIR})")
    args = ap.parse_args(argv)
    if args.write:
        for p in write_split_files(args.write, args.partnet_dir):
            print(p)
        return 0
    for name in available_splits():
        s = load_split(name)
        print(f"{s.label}: {len(s.objects)} objects, {len(s.scenes)} scenes  {s.description}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = [
    "ARTICULATE3D_PREFIX",
    "SETTINGS",
    "CaptureSpec",
    "ObjectItem",
    "SceneItem",
    "SeedRange",
    "Split",
    "articulate3d_split",
    "available_splits",
    "fingerprint",
    "load_split",
    "pm_room_scene",
    "read_split",
    "split_definitions",
    "write_split_files",
]
