"""The seed's ablations as configurations of the training / evaluation pipeline.

Each ``Variant`` is a real switch of the code that trains and runs the predictor:

| variant | switch |
|---|---|
| ``full`` | the FunArt configuration: frozen SC-VAE features (Z + F0), mask-centroid + offset origins, cardinal loss, motion-loss warm-up, GT-mesh + reconstructed training geometry |
| ``funusd`` | FunUSD-style: the same decoder on a plain sparse-conv encoder trained from scratch (``funart.baselines.funusd``) |
| ``f0_only`` | ``ModelConfig.use_latent_tokens = False``: the decoder sees F0 surface tokens only |
| ``svd_axis`` | the ``full`` weights; each part's axis from an SVD of its predicted cells (``svd_axes``) instead of the axis head |
| ``absolute_origin`` | ``ModelConfig.origin_mode = "absolute"``: origins regressed directly |
| ``no_cardinal`` | ``LossWeights.cardinal = 0`` |
| ``no_motion_warmup`` | ``TrainConfig.motion_warmup_epochs = 0`` |
| ``no_recon_training`` | training examples from GT meshes only (no reconstructed O-Voxels) |

Reconstructed training examples (``recon_example``): an instance of a fused map (TSDF-route
O-Voxel, world frame) labelled from its GT object (``transfer_labels`` with the object's pose),
kinematics mapped into the O-Voxel's canonical frame (``instances_from_labels`` with
``T_frame_obj``): the same inputs the predictor sees at ``funart run`` time.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np

from funart.errors import ConfigError, listed
from funart.scene import ArticulatedObject, Joint

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Variant:
    name: str
    description: str
    model: dict = field(default_factory=dict)
    """ModelConfig overrides."""
    loss: dict = field(default_factory=dict)
    """LossWeights overrides."""
    train: dict = field(default_factory=dict)
    """TrainConfig overrides."""
    recon_training: bool = True
    axis_source: str = "head"
    """"head" (the model's axis) or "svd" (``svd_axes`` of the predicted cells)."""
    encoder: str = "backbone"
    """"backbone" (frozen SC-VAE features) or "funusd" (a sparse-conv encoder trained from scratch)."""
    reuse: str | None = None
    """evaluate another variant's weights (inference-only switches)."""

    def __post_init__(self) -> None:
        if self.axis_source not in ("head", "svd"):
            raise ConfigError(f"Variant[{self.name}].axis_source: {self.axis_source!r}, expected head or svd")
        if self.encoder not in ("backbone", "funusd"):
            raise ConfigError(f"Variant[{self.name}].encoder: {self.encoder!r}, expected backbone or funusd")

    def model_config(self, base):
        return dataclasses.replace(base, **self.model) if self.model else base

    def loss_weights(self, base):
        return dataclasses.replace(base, **self.loss) if self.loss else base

    def train_config(self, base):
        return dataclasses.replace(base, **self.train) if self.train else base


VARIANTS: tuple[Variant, ...] = (
    Variant("full", "FunArt: frozen SC-VAE Z + F0, centroid + offset origins, cardinal loss, motion warm-up, GT + reconstructed training geometry"),
    Variant("funusd", "FunUSD-style: same decoder on a plain sparse-conv encoder trained from scratch", encoder="funusd"),
    Variant("f0_only", "F0 features only (no Z tokens in the decoder memory)", model={"use_latent_tokens": False}),
    Variant("svd_axis", "axes from an SVD of the predicted cells (full weights)", axis_source="svd", reuse="full"),
    Variant("absolute_origin", "absolute origin regression (no mask centroid)", model={"origin_mode": "absolute"}),
    Variant("no_cardinal", "without the cardinal-axis loss", loss={"cardinal": 0.0}),
    Variant("no_motion_warmup", "without the motion-loss warm-up", train={"motion_warmup_epochs": 0.0}),
    Variant("no_recon_training", "without reconstructed-geometry training (GT meshes only)", recon_training=False),
)


def get_variant(name: str) -> Variant:
    for v in VARIANTS:
        if v.name == name:
            return v
    raise ConfigError(f"unknown ablation variant {name!r}; available: {listed([v.name for v in VARIANTS])}")


def svd_axes(pred: ArticulatedObject, cells_obj: np.ndarray) -> ArticulatedObject:
    """The prediction with every movable part's axis replaced by an SVD estimate of its cells.

    cells_obj: (N, 3) positions of the O-Voxel cells its masks index, in its object frame.
    Revolute: the direction of largest spread (a door's hinge runs along its longer side);
    prismatic: the direction of least spread (a drawer front's normal). Origins, ranges and
    masks stay; the sign follows the head's axis (sign-free metrics; keeps the range's sense).
    """
    out = dataclasses.replace(pred, parts=[dataclasses.replace(p) for p in pred.parts])
    for part in out.parts:
        if part.kind == "fixed" or part.grounding is None or part.grounding.mask is None or len(part.grounding.mask) < 3:
            continue
        pts = np.asarray(cells_obj, dtype=np.float64)[part.grounding.mask]
        _, _, vt = np.linalg.svd(pts - pts.mean(0), full_matrices=False)
        axis = vt[0] if part.kind == "rotational" else vt[-1]
        if np.dot(axis, part.joint.axis) < 0:
            axis = -axis
        j = part.joint
        part.joint = Joint(j.type, tuple(axis / np.linalg.norm(axis)), j.origin, j.lower, j.upper, j.parent)
        part.extras = {**part.extras, "axis_source": "svd"}
    return out


def recon_example(name: str, ov, gt_obj, extractor, label_distance_m: float = 0.03):
    """A TrainingExample from a reconstructed (world-frame) O-Voxel of ``gt_obj`` (see the module docstring)."""
    from funart.model.adapters import tokens_from_features
    from funart.ovoxel import transfer_labels
    from funart.train.build import instances_from_labels
    from funart.train.data import TrainingExample

    labels = transfer_labels(ov, gt_obj, max(label_distance_m, 2 * ov.voxel_size_m), T_frame_obj=gt_obj.T_world_obj)
    feats = extractor(ov)
    tokens = tokens_from_features(feats, ov.canonical, meta={"object": gt_obj.name, "route": "tsdf"})
    inst, part_instance, fie_instance = instances_from_labels(gt_obj, labels.part, labels.fie, ov.canonical, T_frame_obj=gt_obj.T_world_obj)
    return TrainingExample(name, tokens, part_instance, fie_instance, inst), labels


__all__ = ["VARIANTS", "Variant", "get_variant", "recon_example", "svd_axes"]
