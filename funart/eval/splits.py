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
  native SC-VAE's and the predictor's validation objects), GT objects + every one of them
  scanned, two to a room, against walls and in corners at varied yaw (``funart.eval.pm_rooms``):
  the PartNet-Mobility numbers of a trained model belong on this split, not on pm-dev.
- ``pm-extra-val``: the 10 objects of the extra set (doors, a lamp, switches) held out of every
  network (``PM_EXTRA_HELDOUT_IDS``), GT objects + all of them scanned, three to a room, the
  switches mounted on the walls.
- ``pm-user``: written instead of pm-dev / pm-val for a PartNet-Mobility root that does not hold
  the pm-val objects (a user's own data, ``--partnet-dir ROOT``): every object of its INDEX.tsv
  as GT objects and all of them scanned, two to a room; the file records the root.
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
import sys
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from funart.errors import ConfigError, InputError, listed, shown
from funart.eval.pm_rooms import Placement, pm_room_scene
from funart.eval.pm_splits import PM_EXTRA_HELDOUT_IDS, PM_HELDOUT_IDS, holds, pm_dev, pm_extra_val, pm_user, pm_val
from funart.eval.split_items import SETTINGS, CaptureSpec, ObjectItem, SceneItem, SeedRange, Setting  # noqa: F401 (re-exported)
from funart.fsio import atomic_write_text

log = logging.getLogger(__name__)

SPLIT_SCHEMA = "funart.split"
SPLIT_SCHEMA_VERSION = 1
REPO_ROOT = Path(__file__).resolve().parents[2]
SPLITS_DIR = Path(os.environ.get("FUNART_SPLITS_DIR", REPO_ROOT / "benchmarks" / "splits"))
PARTNET_DIR = Path(os.environ.get("FUNART_PARTNET_DIR", REPO_ROOT.parent / "shared" / "data" / "partnet-mobility"))
PARTNET_EXTRA_DIR = Path(os.environ.get("FUNART_PARTNET_EXTRA_DIR", REPO_ROOT.parent / "shared" / "data" / "partnet-mobility-extra"))
# split files name their PartNet-Mobility root by one of these keys, or by an absolute path
PARTNET_ROOTS = {"partnet-mobility": PARTNET_DIR, "partnet-mobility-extra": PARTNET_EXTRA_DIR}
ARTICULATE3D_PREFIX = "articulate3d:"

# the item types live in funart.eval.split_items, the PartNet-Mobility definitions in funart.eval.pm_splits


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
    """PartNet-Mobility root overriding the file's ``partnet_root`` (``load_split(partnet_dir=...)``)."""
    partnet_root: str | None = None
    """the file's root: a key of ``PARTNET_ROOTS`` or an absolute path (user splits)."""

    @property
    def pm_root(self) -> Path:
        """The PartNet-Mobility root the objects of this split are read from."""
        if self.partnet_dir:
            return Path(self.partnet_dir)
        root = self.partnet_root or "partnet-mobility"
        return PARTNET_ROOTS.get(root, Path(root))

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
            placements = item.pm_placements
            objects = [self.materialise_object(ObjectItem(f"pm_{p.pm_id}", "partnet-mobility", "object", pm_id=p.pm_id)) for p in placements]
            return pm_room_scene(objects, placements, item.id)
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
        root = self.pm_root
        if not (root / "INDEX.tsv").is_file():
            env = "FUNART_PARTNET_EXTRA_DIR" if self.partnet_root == "partnet-mobility-extra" else "FUNART_PARTNET_DIR"
            raise InputError(
                f"split {self.name}: PartNet-Mobility data not found at {root} (expected INDEX.tsv; set {env} or pass partnet_dir)"
            )
        from funart.datasets.partnet_mobility import read_index

        for entry in read_index(root):
            if entry.id == str(pm_id):
                folder = root / entry.id
                return (folder if folder.is_dir() else root / entry.source_folder), entry
        raise InputError(f"split {self.name}: PartNet-Mobility object {pm_id!r} is not listed in {root / 'INDEX.tsv'}")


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
        "name": "funart-synth-train", "version": 2, "generator": _procgen_versions(),
        "description": "FunArt-Synth training range: procedural objects of every category and composed scenes, seeds [0, 100000).",
        "categories": list(CATEGORIES), "object_seeds": [0, 100000], "scene_seeds": [0, 100000],
        "smoke": {"object_seeds": [0, 100000], "scene_seeds": [0, 100000]},
    }


def split_definitions(partnet_dir: str | Path | None = None, partnet_extra_dir: str | Path | None = None) -> dict[str, dict]:
    """Every split's file content (without fingerprint), from code.

    partnet_dir: a root holding the pm-val objects gives pm-dev and pm-val, any other root
    pm-user (absent: no PartNet-Mobility split). partnet_extra_dir: the extra set's root gives
    pm-extra-val (absent: skipped; present without the pm-extra-val objects: an error).
    """
    defs = {
        "funart-synth-train": _synth_train(),
        "funart-synth-val": _synth("funart-synth-val", 2, (100000, 100001), tuple(range(200000, 200005)),
                                   "FunArt-Synth validation: 2 procedural objects per category (GT objects) and 5 composed scenes of 4 objects (captured + reconstructed)."),
        "funart-synth-test": _synth("funart-synth-test", 2, (300000, 300001), tuple(range(400000, 400005)),
                                    "FunArt-Synth test: 2 procedural objects per category and 5 composed scenes of 4 objects; held out."),
    }
    root = Path(partnet_dir or PARTNET_DIR)
    if (root / "INDEX.tsv").is_file():
        if holds(root, PM_HELDOUT_IDS):
            defs["pm-dev"] = pm_dev(root)
            defs["pm-val"] = pm_val(root)
        else:
            log.info("%s does not hold the pm-val objects: writing pm-user (all its objects)", root)
            defs["pm-user"] = pm_user(root)
    elif partnet_dir is not None:
        raise InputError(f"--partnet-dir {root}: no INDEX.tsv (expected a PartNet-Mobility root)")
    extra = Path(partnet_extra_dir or PARTNET_EXTRA_DIR)
    if (extra / "INDEX.tsv").is_file():
        if not holds(extra, PM_EXTRA_HELDOUT_IDS):
            raise InputError(f"{extra / 'INDEX.tsv'}: lacks some pm-extra-val objects {listed(PM_EXTRA_HELDOUT_IDS)}")
        defs["pm-extra-val"] = pm_extra_val(extra)
    elif partnet_extra_dir is not None:
        raise InputError(f"--partnet-extra-dir {extra}: no INDEX.tsv (expected the PartNet-Mobility extra set)")
    return defs


def fingerprint(content: dict) -> str:
    """sha256 of the canonical JSON of a split file's content (the ``fingerprint`` key excluded)."""
    body = {k: v for k, v in content.items() if k != "fingerprint"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def split_file_text(content: dict) -> str:
    full = {"schema": SPLIT_SCHEMA, "schema_version": SPLIT_SCHEMA_VERSION, **content}
    full["fingerprint"] = fingerprint(full)
    return json.dumps(full, indent=1) + "\n"


def write_split_files(folder: str | Path = SPLITS_DIR, partnet_dir: str | Path | None = None, partnet_extra_dir: str | Path | None = None) -> list[Path]:
    """(Re)write every split file from ``split_definitions`` (atomic); returns the paths."""
    out = []
    for name, content in split_definitions(partnet_dir, partnet_extra_dir).items():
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
        try:
            if cls is SceneItem and isinstance(d.get("capture"), dict):
                d["capture"] = CaptureSpec(**d["capture"])
            if cls is SceneItem and isinstance(d.get("placements"), list):
                d["placements"] = tuple(Placement(**pl) for pl in d["placements"])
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
        raise InputError(f"{where}: expected [start, stop], got {shown(value)}")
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
        raise InputError(f"{path}: schema {shown(data.get('schema'))} v{shown(data.get('schema_version'))}, expected {shown(SPLIT_SCHEMA)} v{SPLIT_SCHEMA_VERSION}")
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
        partnet_root=data.get("partnet_root"),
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
    ap.add_argument("--partnet-dir", type=Path, default=None,
                    help=f"PartNet-Mobility root (default {PARTNET_DIR}): pm-dev + pm-val when it holds the pm-val objects, else pm-user (all its objects)")
    ap.add_argument("--partnet-extra-dir", type=Path, default=None, help=f"the extra set's root for pm-extra-val (default {PARTNET_EXTRA_DIR})")
    args = ap.parse_args(argv)
    if args.write:
        try:
            paths = write_split_files(args.write, args.partnet_dir, args.partnet_extra_dir)
        except InputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        for p in paths:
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
    "PM_EXTRA_HELDOUT_IDS",
    "PM_HELDOUT_IDS",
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
    "read_split",
    "split_definitions",
    "write_split_files",
]
