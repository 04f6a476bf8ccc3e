"""The training dataset interface: ``TrainingExample`` and its preparation for the model.

A TrainingExample is one object: its backbone tokens (canonical frame), per-surface-row instance
ids and the instances' kinematics and labels. Instances are movable parts (rotational /
prismatic) and FIEs (functional); an FIE's rows are also rows of its owning part, so each row has
two ids: ``part_instance`` (the movable part it belongs to) and ``fie_instance`` (the FIE).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from funart.errors import ModelError, listed
from funart.model.config import FUNCTIONAL, MOVABLE_CLASSES, ModelConfig
from funart.model.targets import InstanceTargets, ObjectTargets, object_targets
from funart.model.tokens import ObjectTokens, SelectedTokens, TokenBatch, collate_tokens, random_token_selection, select_tokens

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainingExample:
    """One object for training.

    tokens: ObjectTokens (canonical frame). part_instance / fie_instance: (N_all,) int64 per F0
    row, index into ``instances`` or -1 (base / no FIE). part ids must point at movable
    instances, FIE ids at functional ones.
    """

    name: str
    tokens: ObjectTokens
    part_instance: np.ndarray
    fie_instance: np.ndarray
    instances: InstanceTargets

    def __post_init__(self) -> None:
        n, G = self.tokens.num_surface, self.instances.num_instances
        for attr, allowed in (("part_instance", MOVABLE_CLASSES), ("fie_instance", (FUNCTIONAL,))):
            ids = np.asarray(getattr(self, attr), dtype=np.int64)
            if ids.shape != (n,):
                raise ModelError(f"TrainingExample[{self.name}].{attr}: expected shape ({n},), got {ids.shape}")
            if ids.size and (ids.min() < -1 or ids.max() >= G):
                raise ModelError(f"TrainingExample[{self.name}].{attr}: ids must be in -1..{G - 1}, got {ids.min()}..{ids.max()}")
            used = np.unique(ids[ids >= 0])
            bad = [int(g) for g in used if self.instances.classes[g] not in allowed]
            if bad:
                raise ModelError(f"TrainingExample[{self.name}].{attr}: instances {listed(bad)} have the wrong class for this id array")
            object.__setattr__(self, attr, ids)


@dataclass(frozen=True)
class PreparedExample:
    """A TrainingExample after token selection: what a training step consumes."""

    name: str
    selected: SelectedTokens
    targets: ObjectTargets


def _check_channels(example: TrainingExample, cfg: ModelConfig) -> None:
    if example.tokens.f0.shape[1] != cfg.f0_dim or example.tokens.z.shape[1] != cfg.z_dim:
        raise ModelError(
            f"example {example.name}: features have {example.tokens.f0.shape[1]} F0 / {example.tokens.z.shape[1]} Z channels, "
            f"preset {cfg.name!r} expects {cfg.f0_dim} / {cfg.z_dim}"
        )


def _with_selection(example: TrainingExample, sel: SelectedTokens) -> PreparedExample:
    return PreparedExample(example.name, sel, object_targets(example.instances, example.part_instance, example.fie_instance, sel.surface_index))


def prepare_example(example: TrainingExample, cfg: ModelConfig) -> PreparedExample:
    """Select tokens (deterministic FPS) and gather the targets on them."""
    _check_channels(example, cfg)
    return _with_selection(example, select_tokens(example.tokens, cfg.num_surface_tokens, cfg.num_latent_tokens))


def resample_example(example: TrainingExample, cfg: ModelConfig, rng: np.random.Generator) -> PreparedExample:
    """Like ``prepare_example`` with a randomised token draw (``random_token_selection``): the
    training-time augmentation of ``TrainConfig.token_resample``."""
    _check_channels(example, cfg)
    return _with_selection(example, random_token_selection(example.tokens, cfg.num_surface_tokens, cfg.num_latent_tokens, rng))


def collate(batch: list[PreparedExample], device=None) -> tuple[TokenBatch, list[ObjectTargets]]:
    return collate_tokens([p.selected for p in batch], device), [p.targets.to(device) for p in batch]
