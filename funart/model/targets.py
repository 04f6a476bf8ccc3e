"""Training targets: ground-truth instances of one object in the canonical frame.

An instance is a movable part (class rotational / prismatic) or an FIE (class functional).
Per surface token an object stores two instance ids, because an FIE is a region of its owner's
mesh: a handle token belongs to the handle instance AND to the door instance.

Conventions (README "Conventions"): only movable parts (doors, drawers, lids, flaps, sliding
panels, windows) are rotational / prismatic queries. Knobs, buttons and switches are FIEs, i.e.
functional queries, even when they carry their own joint (``FunctionalElement.joint``); their
tokens are also tokens of the body they sit on. Void parts (wheels, casters) are no instance:
their tokens are background for the part queries. ``funart.train.build.instances_from_labels``
applies this to ground-truth objects.

Kinematics are canonical: axes unchanged, origins tau(o), prismatic limits scaled by s,
revolute limits in rad. The axis prediction is sign-free, so the range target is made sign-free
too: with the axis flipped when |lower| > |upper|, the range becomes [-upper, -lower] and its
centre is >= 0; targets are (|lower + upper| / 2, (upper - lower) / 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from funart.errors import ModelError
from funart.model.config import CLASS_NAMES, FUNCTIONAL, MOVABLE_CLASSES, NO_PART, ROTATIONAL


@dataclass(frozen=True)
class InstanceTargets:
    """G ground-truth instances of one object (numpy, canonical frame).

    classes: (G,) int64 in {ROTATIONAL, PRISMATIC, FUNCTIONAL}.
    labels: (G,) int64 index into FINE_LABELS, -1 = unknown (no label loss).
    axis: (G, 3) float32 unit (zeros for FIEs). origin: (G, 3) float32 canonical (zeros for FIEs).
    limits: (G, 2) float32 [lower, upper] (rad or canonical length), NaN where there are none
    (continuous joints, FIEs).
    """

    classes: np.ndarray
    labels: np.ndarray
    axis: np.ndarray
    origin: np.ndarray
    limits: np.ndarray

    def __post_init__(self) -> None:
        G = len(self.classes)
        for name, shape in (("labels", (G,)), ("axis", (G, 3)), ("origin", (G, 3)), ("limits", (G, 2))):
            if np.shape(getattr(self, name)) != shape:
                raise ModelError(f"InstanceTargets.{name}: expected shape {shape}, got {np.shape(getattr(self, name))}")
        classes = np.asarray(self.classes, dtype=np.int64)
        if G and (classes.min() < 0 or classes.max() >= NO_PART):
            raise ModelError(f"InstanceTargets.classes: expected values in 0..{NO_PART - 1} ({CLASS_NAMES[:-1]}), got {classes.tolist()}")
        object.__setattr__(self, "classes", classes)
        object.__setattr__(self, "labels", np.asarray(self.labels, dtype=np.int64))
        for name in ("axis", "origin", "limits"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=np.float32))
        movable = np.isin(classes, MOVABLE_CLASSES)
        norms = np.linalg.norm(self.axis[movable], axis=-1)
        if np.any(np.abs(norms - 1.0) > 1e-3):
            raise ModelError(f"InstanceTargets.axis: movable instances need unit axes, got norms {norms.tolist()}")

    @property
    def num_instances(self) -> int:
        return len(self.classes)

    @classmethod
    def empty(cls) -> "InstanceTargets":
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2)))


def instance_masks(part_instance: np.ndarray, fie_instance: np.ndarray, num_instances: int) -> np.ndarray:
    """(G, T) bool masks from per-token ids (T,) (-1 = none): token t is in g iff either id is g."""
    ids = np.arange(num_instances)[:, None]
    return (np.asarray(part_instance)[None] == ids) | (np.asarray(fie_instance)[None] == ids)


def sign_free_range(limits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(G, 2) [lower, upper] -> (centre >= 0, half-width) (G,) each; NaN rows stay NaN."""
    lo, hi = limits[:, 0], limits[:, 1]
    return np.abs(lo + hi) / 2.0, (hi - lo) / 2.0


@dataclass
class ObjectTargets:
    """One object's targets on its selected surface tokens, as tensors for the criterion.

    masks: (G, N) float {0, 1}; classes (G,) long; labels (G,) long (-1 ignore);
    axis (G, 3); origin (G, 3); range_centre / range_half_width (G,); has_range (G,) bool.
    """

    masks: torch.Tensor
    classes: torch.Tensor
    labels: torch.Tensor
    axis: torch.Tensor
    origin: torch.Tensor
    range_centre: torch.Tensor
    range_half_width: torch.Tensor
    has_range: torch.Tensor

    @property
    def num_instances(self) -> int:
        return int(self.classes.shape[0])

    @property
    def is_movable(self) -> torch.Tensor:
        return (self.classes == MOVABLE_CLASSES[0]) | (self.classes == MOVABLE_CLASSES[1])

    @property
    def is_rotational(self) -> torch.Tensor:
        return self.classes == ROTATIONAL

    def to(self, device) -> "ObjectTargets":
        return ObjectTargets(**{k: v.to(device) for k, v in self.__dict__.items()})


def object_targets(
    instances: InstanceTargets, part_instance: np.ndarray, fie_instance: np.ndarray, surface_index: np.ndarray
) -> ObjectTargets:
    """Targets on the selected tokens: per-token ids (N_all,) gathered at ``surface_index`` (N,).

    Instances with no selected token are dropped (nothing to predict them from).
    """
    masks = instance_masks(np.asarray(part_instance)[surface_index], np.asarray(fie_instance)[surface_index], instances.num_instances)
    seen = masks.any(1)
    if not seen.all():
        masks = masks[seen]
        instances = InstanceTargets(*(getattr(instances, f)[seen] for f in ("classes", "labels", "axis", "origin", "limits")))
    centre, half = sign_free_range(instances.limits)
    has_range = np.isfinite(centre) & np.isfinite(half) & np.isin(instances.classes, MOVABLE_CLASSES)
    functional = instances.classes == FUNCTIONAL
    return ObjectTargets(
        masks=torch.from_numpy(masks.astype(np.float32)),
        classes=torch.from_numpy(instances.classes),
        labels=torch.from_numpy(instances.labels),
        axis=torch.from_numpy(np.where(functional[:, None], 0.0, instances.axis).astype(np.float32)),
        origin=torch.from_numpy(np.where(functional[:, None], 0.0, instances.origin).astype(np.float32)),
        range_centre=torch.from_numpy(np.where(has_range, centre, 0.0).astype(np.float32)),
        range_half_width=torch.from_numpy(np.where(has_range, half, 0.0).astype(np.float32)),
        has_range=torch.from_numpy(has_range),
    )
