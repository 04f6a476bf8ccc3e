"""A training recipe: data sources with explicit splits, and the stages that train on them.

Recipes are TOML files (``funart/train/recipes/*.toml``; ``funart train --recipe NAME|PATH``)::

    [data]                      # what prepare / features / recon build under the work folder
    work = "/tmp/funart_pred"   # default work folder (--work overrides)
    resolution = 64             # O-Voxel resolution of the GT-mesh examples
    label_distance_voxels = 2.0 # transfer_labels gate, in voxels
    seed = 1234                 # one generator drawn by the sources in order (yaws)
    backbone = "native"
    preset = "cpu"
    [[data.sources]]            # funart.train.sources: kind, split, and the kind's fields
    kind = "procedural"
    split = "train"
    seeds = "0:12"

    [[stages]]                  # trained in order; each a run folder <work>/<name>
    name = "stage1"
    init_from = "previous"      # or a path, or absent (fresh)
    train = { epochs = 50, lr = 1e-3 }   # TrainConfig fields
    loss = { dice = 5 }                  # LossWeights fields
    model = { dropout = 0.1 }            # ModelConfig fields over the preset
    stop_after = 22                      # epochs trained by this stage (resumable)
    recon_scenes = "0:61"                # reconstructed examples of these scenes ("all" / "none")
    pm_scaled = 0                        # stretched PM copies k < pm_scaled
    repeat_pm = 1                        # PM examples listed this many times per epoch

Splits are explicit: every source names its split; "train" is trained on, every other split
is validated on (``val_splits`` lists them in order). Relative paths are read from the current
directory. Unknown fields are errors, so a typo cannot silently train something else.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from funart.errors import ConfigError, listed
from funart.train.config import TrainConfig

RECIPES = Path(__file__).with_name("recipes")

_DATA_FIELDS = {"work", "resolution", "label_distance_voxels", "seed", "backbone", "preset", "sources"}
_STAGE_FIELDS = {"name", "init_from", "train", "loss", "model", "stop_after", "recon_scenes", "pm_scaled", "repeat_pm"}
STAGE_DEFAULT_TRAIN = {"seed": 0, "device": "cpu", "plot_every": 1, "torch_threads": 1}
"""TrainConfig fields a stage sets unless its ``train`` table does (CPU, one thread, seed 0, curves every epoch)"""


@dataclass(frozen=True)
class Stage:
    """One training run of a recipe (its run folder is ``<work>/<name>``)."""

    name: str
    train: TrainConfig
    loss: dict = field(default_factory=dict)
    """LossWeights fields over the defaults"""
    model: dict = field(default_factory=dict)
    """ModelConfig fields over the preset"""
    init_from: str | None = None
    """"previous" (the stage before's checkpoints/last), a checkpoint / weights path, or None"""
    stop_after: int | None = None
    recon_scenes: str | list = "all"
    """reconstructed examples of these scenes: "all", "none", "A:B" or a list of ints / ranges"""
    pm_scaled: int = 0
    repeat_pm: int = 1


@dataclass
class Recipe:
    """A loaded recipe (``load_recipe``): the data it builds and the stages that train on it."""

    name: str
    path: Path
    work: Path
    """where every intermediate and run folder lives"""
    resolution: int = 64
    label_distance_voxels: float = 2.0
    seed: int = 1234
    """the one generator the sources draw from, in recipe order"""
    backbone: str = "native"
    preset: str = "cpu"
    sources: list = field(default_factory=list)
    """``funart.train.sources`` objects, each with its split"""
    stages: list[Stage] = field(default_factory=list)
    raw: dict = field(default_factory=dict)

    def specs(self) -> list:
        """Every source's specs, drawn in recipe order from one generator (``data.seed``)."""
        import numpy as np

        rng = np.random.default_rng(self.seed)
        return [dataclasses.replace(s, source_index=i) for i, src in enumerate(self.sources) for s in src.specs(rng)]

    def source_of(self, spec):
        """The source that made ``spec`` (to load its object)."""
        if 0 <= spec.source_index < len(self.sources):
            return self.sources[spec.source_index]
        for src in self.sources:
            if src.split == spec.split and _source_code(src) == spec.source:
                return src
        raise ConfigError(f"{self.path}: no source of split {spec.split!r} makes {spec.source} objects ({spec.name})")

    @property
    def val_splits(self) -> list[str]:
        return list(dict.fromkeys(s.split for s in self.sources if s.split != "train"))

    def stage(self, name: str) -> Stage:
        for s in self.stages:
            if s.name == name:
                return s
        raise ConfigError(f"{self.path}: no stage {name!r}; stages: {listed([s.name for s in self.stages])}")

    def previous(self, stage: Stage) -> Stage | None:
        i = self.stages.index(stage)
        return self.stages[i - 1] if i else None

    def reconstructed(self):
        found = [s for s in self.sources if s.kind == "reconstructed"]
        return found[0] if found else None


def _source_code(src) -> str:
    return {"procedural": "procgen", "partnet-mobility": "partnet"}.get(src.kind, src.kind)


def resolve_recipe(name_or_path: str) -> Path:
    """A recipe file: a path, or the name of a shipped recipe (funart/train/recipes/NAME.toml)."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    shipped = RECIPES / f"{name_or_path}.toml"
    if shipped.is_file():
        return shipped
    names = sorted(q.stem for q in RECIPES.glob("*.toml"))
    raise ConfigError(f"--recipe {name_or_path}: no such file, and not a shipped recipe ({names})")


def _check_fields(table: dict, allowed: set[str], where: str) -> None:
    unknown = set(table) - allowed
    if unknown:
        raise ConfigError(f"{where}: unknown fields {listed(sorted(unknown))}; allowed: {listed(sorted(allowed))}")


def _train_config(table: dict, where: str) -> TrainConfig:
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    _check_fields(table, names, where)
    try:
        return TrainConfig(**{**STAGE_DEFAULT_TRAIN, **table})
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def load_recipe(name_or_path: str, work: str | Path | None = None) -> Recipe:
    """Read and check a recipe (see the module docstring); ``work`` overrides ``data.work``."""
    from funart.train.sources import make_source

    path = resolve_recipe(name_or_path)
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the recipe: {exc}") from None
    _check_fields(raw, {"data", "stages", "description"}, str(path))
    data = raw.get("data", {})
    _check_fields(data, _DATA_FIELDS, f"{path}: [data]")
    sources = [make_source(t, f"{path}: data.sources[{i}]") for i, t in enumerate(data.get("sources", []))]
    stages = []
    for i, t in enumerate(raw.get("stages", [])):
        where = f"{path}: stages[{i}]"
        _check_fields(t, _STAGE_FIELDS, where)
        if not isinstance(t.get("name"), str) or not t["name"]:
            raise ConfigError(f"{where}.name: expected a run folder name")
        recon = t.get("recon_scenes", "all")
        if recon not in ("all", "none"):
            from funart.train.sources import parse_range

            parse_range(recon, f"{where}.recon_scenes")
        repeat = t.get("repeat_pm", 1)
        if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
            raise ConfigError(f"{where}.repeat_pm: expected an integer >= 1, got {repeat!r}")
        stages.append(Stage(t["name"], _train_config(t.get("train", {}), f"{where}.train"), dict(t.get("loss", {})), dict(t.get("model", {})),
                            t.get("init_from"), t.get("stop_after"), recon, int(t.get("pm_scaled", 0)), repeat))
    if len({s.name for s in stages}) != len(stages):
        raise ConfigError(f"{path}: stage names must be unique, got {listed([s.name for s in stages])}")
    return Recipe(path.stem, path, Path(work or data.get("work", "/tmp/funart_pred")), int(data.get("resolution", 64)),
                  float(data.get("label_distance_voxels", 2.0)), int(data.get("seed", 1234)), data.get("backbone", "native"),
                  data.get("preset", "cpu"), sources, stages, raw)
