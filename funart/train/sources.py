"""Pluggable data sources of training and validation objects.

A source turns its recipe table (``[[data.sources]]``, ``funart.train.recipe``) into ``Spec``s,
one per object variant, each with an explicit split ("train" or a validation split's name), and
loads the object a spec names. Registered kinds:

- ``procedural``: ``funart.procgen`` objects of the given categories and seeds, each at yaw 0
  or (``yaw = "half-random"``) for half of them a random multiple of 90 deg;
- ``partnet-mobility``: PartNet-Mobility GT objects (``ids`` / ``exclude`` by id or by the name
  of a split's id list such as "pm-val"), ``variants`` copies (yaw 0, then random multiples of
  90 deg; ``yaw_seed``: from the source's own generator) and ``scaled`` stretched copies
  (``funart.train.augment``, their own generator), each mirrored with probability ``mirror``
  and turned by a further uniform yaw in +-``yaw_jitter_deg``;
- ``reconstructed``: composed procedural scenes captured, fused and split into map instances
  by ``funart run``'s own stages (``funart.train.recon``); built by ``funart train recon``,
  not by ``prepare``;
- ``synthetic``: planted examples without geometry (smoke runs, tests), written by ``features``.

A new source (new data) is a class with ``specs(rng)`` and ``load(spec)`` registered with
``register_source``, or named in a recipe as ``kind = "package.module:Class"``.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from funart.errors import ConfigError, listed, shown


@dataclass(frozen=True)
class Spec:
    """One object variant to prepare: its example name, source, split and how it is posed."""

    name: str
    source: str  # procgen | partnet
    split: str  # train | a validation split (val_pg, val_pm, ...)
    category: str
    seed: int = -1
    pm_id: str = ""
    yaw_quarters: int = 0
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)  # funart.train.augment.scale_object factors (x < 0: mirrored)
    yaw_deg: float = 0.0
    """a further turn about +z after the quarter turns (degrees; stretched copies' yaw jitter)"""
    source_index: int = -1
    """which of the recipe's sources made it (``Recipe.specs`` sets it; two sources of one kind and
    split, e.g. two PartNet-Mobility roots, load from their own root)"""


def parse_range(text, where: str) -> list[int]:
    """"A:B" -> [A, ..., B-1]; a list of ints and "A:B" strings -> their union in order."""
    items = text if isinstance(text, list) else [text]
    out: list[int] = []
    for item in items:
        if isinstance(item, int) and not isinstance(item, bool):
            out.append(item)
            continue
        lo, sep, hi = str(item).partition(":")
        if not (sep and lo.isdigit() and hi.isdigit() and int(lo) < int(hi)):
            raise ConfigError(f"{where}: {item!r}, expected an integer or A:B (integers, 0 <= A < B)")
        out.extend(range(int(lo), int(hi)))
    return out


def _ids(value, where: str) -> list[str] | None:
    """A list of PartNet-Mobility ids, or the name of a split whose ids are meant ("pm-val",
    "pm-extra-val")."""
    if value is None:
        return None
    if isinstance(value, str):
        from funart.eval.splits import PM_EXTRA_HELDOUT_IDS, PM_HELDOUT_IDS

        named = {"pm-val": PM_HELDOUT_IDS, "pm-extra-val": PM_EXTRA_HELDOUT_IDS}
        if value not in named:
            raise ConfigError(f"{where}: {shown(value)}, expected a list of ids or one of {listed(sorted(named))}")
        return list(named[value])
    return [str(v) for v in value]


@dataclass
class ProceduralSource:
    """``funart.procgen`` objects: seeds (outer) x categories (inner), in that order."""

    split: str
    seeds: list[int]
    categories: list[str] | None = None
    yaw: str = "none"
    """"none" (yaw 0) or "half-random" (yaw 0 with probability 1/2, else 1..3 quarter turns)"""
    prefix: str = ""

    kind = "procedural"

    @classmethod
    def from_table(cls, t: dict, where: str) -> "ProceduralSource":
        from funart.procgen import CATEGORIES

        cats = t.get("categories")
        if cats is not None and (not isinstance(cats, list) or set(cats) - set(CATEGORIES)):
            raise ConfigError(f"{where}.categories: {cats!r}, expected a list of {listed(CATEGORIES)}")
        if t.get("yaw", "none") not in ("none", "half-random"):
            raise ConfigError(f"{where}.yaw: {shown(t.get('yaw'))}, expected none or half-random")
        split = t["split"]
        return cls(split, parse_range(t["seeds"], f"{where}.seeds"), cats, t.get("yaw", "none"), t.get("prefix", "pg" if split == "train" else "val"))

    def specs(self, rng: np.random.Generator) -> list[Spec]:
        from funart.procgen import CATEGORIES

        cats = self.categories or list(CATEGORIES)
        out = []
        for s in self.seeds:
            for c in cats:
                if self.yaw == "half-random":
                    yaw = 0 if rng.random() < 0.5 else int(rng.integers(1, 4))
                    out.append(Spec(f"{self.prefix}_{c}_s{s}_y{yaw}", "procgen", self.split, c, seed=s, yaw_quarters=yaw))
                else:
                    out.append(Spec(f"{self.prefix}_{c}_s{s}", "procgen", self.split, c, seed=s))
        return out

    def load(self, spec: Spec):
        from funart.procgen import generate_object

        return generate_object(spec.category, spec.seed, name=spec.category)


@dataclass
class PartNetSource:
    """PartNet-Mobility GT objects of a dataset folder (``funart.datasets.partnet_mobility``)."""

    split: str
    root: Path
    ids: list[str] | None = None
    exclude: list[str] = field(default_factory=list)
    limit: int | None = None
    variants: int = 1
    scaled: int = 0
    scale_seed: int = 4321
    max_stretch: float = 1.3
    prefix: str = ""
    yaw_seed: int | None = None
    """draw this source's yaws from its own generator seeded so (None: the recipe's shared one),
    so adding the source does not change the names of the sources before or after it"""
    mirror: float = 0.0
    """probability that a stretched copy is also mirrored along x (name suffix ``_m``)"""
    yaw_jitter_deg: float = 0.0
    """a stretched copy's further yaw, uniform in +-this (name suffix ``_j<degrees>``); 0: none"""

    kind = "partnet-mobility"

    @classmethod
    def from_table(cls, t: dict, where: str) -> "PartNetSource":
        split = t["split"]
        mirror, jitter = t.get("mirror", 0.0), t.get("yaw_jitter_deg", 0.0)
        if isinstance(mirror, bool) or not isinstance(mirror, (int, float)) or not 0 <= mirror <= 1:
            raise ConfigError(f"{where}.mirror: {shown(mirror)}, expected a probability in [0, 1]")
        if isinstance(jitter, bool) or not isinstance(jitter, (int, float)) or not 0 <= jitter <= 45:
            raise ConfigError(f"{where}.yaw_jitter_deg: {shown(jitter)}, expected degrees in [0, 45]")
        return cls(split, Path(t["root"]), _ids(t.get("ids"), f"{where}.ids"), _ids(t.get("exclude"), f"{where}.exclude") or [],
                   t.get("limit"), int(t.get("variants", 1)), int(t.get("scaled", 0)), int(t.get("scale_seed", 4321)),
                   float(t.get("max_stretch", 1.3)), t.get("prefix", "pm" if split == "train" else "pmval"),
                   None if t.get("yaw_seed") is None else int(t["yaw_seed"]), float(mirror), float(jitter))

    def entries(self) -> list:
        from funart.datasets.partnet_mobility import read_index

        entries = read_index(self.root) if self.root.is_dir() else []
        if self.ids is not None:
            entries = [e for e in entries if e.id in set(self.ids)]
        entries = [e for e in entries if e.id not in set(self.exclude)]
        return entries[: self.limit] if self.limit is not None else entries

    def specs(self, rng: np.random.Generator) -> list[Spec]:
        from funart.datasets.partnet_mobility import category_label
        from funart.train.augment import random_scale_factors

        entries = self.entries()
        if self.yaw_seed is not None:
            rng = np.random.default_rng(self.yaw_seed)
        out = []
        for e in entries:
            cat = category_label(e.category)
            if self.split != "train":  # validation: the object as it is
                out.append(Spec(f"{self.prefix}_{e.id}", "partnet", self.split, cat, pm_id=e.id))
                continue
            for v in range(self.variants):
                yaw = 0 if v == 0 else int(rng.integers(1, 4))
                out.append(Spec(f"{self.prefix}_{e.id}_v{v}_y{yaw}", "partnet", self.split, cat, pm_id=e.id, yaw_quarters=yaw))
        # stretched copies; their own generator, so the specs above are the same with or without
        # them (the copies' draws depend on K: prepare refuses a copy on disk whose factors differ)
        aug = np.random.default_rng(self.scale_seed)
        for e in entries if self.split == "train" else []:
            for k in range(self.scaled):
                yaw, scale = int(aug.integers(0, 4)), random_scale_factors(aug, self.max_stretch)
                name = f"{self.prefix}_{e.id}_a{k}_y{yaw}"
                if self.mirror > 0 and aug.random() < self.mirror:  # drawn only when asked: older recipes keep their copies
                    scale, name = (-scale[0], scale[1], scale[2]), name + "_m"
                jitter = round(float(aug.uniform(-self.yaw_jitter_deg, self.yaw_jitter_deg))) if self.yaw_jitter_deg > 0 else 0
                name += f"_j{jitter}" if jitter else ""
                out.append(Spec(name, "partnet", self.split, category_label(e.category), pm_id=e.id,
                                yaw_quarters=yaw, scale=scale, yaw_deg=float(jitter)))
        return out

    def load(self, spec: Spec):
        from funart.datasets.partnet_mobility import iter_partnet_mobility

        return next(iter_partnet_mobility(self.root, [spec.pm_id]))


@dataclass
class ReconstructedSource:
    """Reconstructed examples of composed funart-synth-train scenes (``funart.train.recon``)."""

    split: str
    scenes: list[int]
    config: dict = field(default_factory=dict)
    """``funart.train.recon.ReconConfig`` fields (objects per scene, capture size, ...)"""

    kind = "reconstructed"

    @classmethod
    def from_table(cls, t: dict, where: str) -> "ReconstructedSource":
        if t["split"] != "train":
            raise ConfigError(f"{where}.split: reconstructed examples are training data, got {t['split']!r}")
        return cls("train", parse_range(t["scenes"], f"{where}.scenes"), {k: v for k, v in t.items() if k not in ("kind", "split", "scenes")})

    def specs(self, rng: np.random.Generator) -> list[Spec]:
        return []  # examples come from scenes (funart train recon), not from per-object specs

    def load(self, spec: Spec):
        raise ConfigError("reconstructed examples are built from scenes by funart train recon")


@dataclass
class SyntheticSource:
    """Planted synthetic examples (``funart.train.synthetic``: features and targets without any
    geometry) for smoke runs and tests; written by ``funart train features`` as they are."""

    split: str
    count: int
    seed: int = 0
    prefix: str = "synthetic"

    kind = "synthetic"

    @classmethod
    def from_table(cls, t: dict, where: str) -> "SyntheticSource":
        return cls(t["split"], int(t["count"]), int(t.get("seed", 0)), t.get("prefix", "synthetic"))

    def specs(self, rng: np.random.Generator) -> list[Spec]:
        return []

    def examples(self, model_cfg) -> list:
        """The examples, sized for the preset (4 N points, 2 L latent tokens)."""
        from dataclasses import replace

        from funart.train.synthetic import synthetic_examples

        made = synthetic_examples(self.count, self.seed, f0_dim=model_cfg.f0_dim, z_dim=model_cfg.z_dim,
                                  n_points=4 * model_cfg.num_surface_tokens, n_latent=2 * model_cfg.num_latent_tokens)
        return [replace(ex, name=f"{self.prefix}_{i}") for i, ex in enumerate(made)]

    def load(self, spec: Spec):
        raise ConfigError("synthetic examples have no object")


SOURCES: dict[str, Callable] = {"procedural": ProceduralSource, "partnet-mobility": PartNetSource, "reconstructed": ReconstructedSource,
                                "synthetic": SyntheticSource}


def register_source(kind: str, cls) -> None:
    """Make ``kind`` usable in recipes: ``cls.from_table(table, where)`` -> an object with
    ``split``, ``specs(rng) -> list[Spec]`` and ``load(spec) -> ArticulatedObject``."""
    SOURCES[kind] = cls


def make_source(table: dict, where: str):
    kind = table.get("kind")
    if not isinstance(table.get("split"), str):
        raise ConfigError(f"{where}.split: expected a split name (train, val_pg, ...), got {shown(table.get('split'))}")
    if kind in SOURCES:
        cls = SOURCES[kind]
    elif isinstance(kind, str) and ":" in kind:
        module, _, name = kind.partition(":")
        try:
            cls = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"{where}.kind: {kind!r} cannot be imported ({exc})") from None
    else:
        raise ConfigError(f"{where}.kind: {kind!r}, expected one of {listed(sorted(SOURCES))} or package.module:Class")
    try:
        return cls.from_table(table, where)
    except KeyError as exc:
        raise ConfigError(f"{where}: missing field {exc}") from None


def yaw_transform(quarters: int, degrees: float = 0.0) -> np.ndarray:
    """A turn about +z by ``quarters`` x 90 deg plus ``degrees``."""
    from funart.geometry import make_transform, rotation_about_axis

    return make_transform(rotation=rotation_about_axis(np.array([0.0, 0.0, 1.0]), quarters * math.pi / 2 + math.radians(degrees)))
