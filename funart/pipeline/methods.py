"""Methods that predict one object from its O-Voxel: the part decoder (alone or merged with the
geometric rules) and the rules alone.

A method's ``predict(ovoxel, name, category, T_world_obj, surface, gt)`` takes the object's
O-Voxel with its tau in the OBJECT frame (so its cells lie where the object's parts are) and
returns the predicted ``ArticulatedObject`` (masks index the O-Voxel's rows). ``surface`` is the
rules' ``GeometricConfig.surface``: "mesh" for GT-mesh O-Voxels, "fused" for the TSDF route,
"auto" to detect. ``gt`` is only read by benchmark oracles. Everything that turns O-Voxels into
predictions (``funart.pipeline.predict``) goes through one of these.
"""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path
from typing import Protocol

import numpy as np

from funart.errors import InputError, ModelError
from funart.scene import ArticulatedObject


class Method(Protocol):
    """What ``funart.pipeline.predict`` calls for every object."""

    name: str

    def predict(self, ovoxel, name: str, category: str, T_world_obj: np.ndarray | None, surface: str = "auto",
                gt=None) -> ArticulatedObject: ...

    def describe(self) -> dict: ...


class DecoderMethod:
    """The part decoder on frozen backbone features; with ``merge`` its parts are merged with the
    geometric rules' on the same O-Voxel (``funart.model.ensemble``: what ``funart predict`` and
    ``funart run`` do unless told ``--decoder-only``)."""

    def __init__(self, predictor, extractor, merge=None, weights: str | None = None):
        self.predictor, self.extractor, self.merge, self.weights = predictor, extractor, merge, weights
        self.name = "funart" if merge is None else "funart+geometric"

    @classmethod
    def load(cls, weights=None, backbone: str = "native", preset: str | None = None, device: str = "auto",
             min_score: float | None = None, decoder_only: bool = False, merge=None, cache_dir=None,
             inference=None, extractor=None) -> "DecoderMethod":
        """Load the weights (default: the shipped ones) and the backbone, and check they fit.

        merge: the ``MergeConfig`` (default ``MergeConfig()``; unused with ``decoder_only``);
        inference: a full ``InferenceConfig`` (overrides ``min_score``); by default the decoder
        alone pools its masks over superpoints (``SuperpointConfig()``) and the merge reads the
        nearest-token masks its weights were fitted on; cache_dir: features cache;
        extractor: an already loaded ``FeatureExtractor`` of ``backbone`` (else loaded here)."""
        from funart.backbone.features import FeatureExtractor, load_backbone
        from funart.model.ensemble import MergeConfig
        from funart.model.inference import InferenceConfig, PartPredictor
        from funart.model.superpoints import SuperpointConfig
        from funart.pipeline.config import DEFAULT_WEIGHTS

        path = Path(weights) if weights else DEFAULT_WEIGHTS
        if not path.is_file():
            raise InputError(f"predictor weights {path} not found (pass --weights PATH, or train them: funart train)")
        if inference is None:
            inference = InferenceConfig(**({} if min_score is None else {"min_score": min_score}),
                                        superpoints=SuperpointConfig() if decoder_only else None)
        predictor = PartPredictor.from_weights(path, preset=preset, device=device, config=inference)
        bb = extractor.backbone if extractor is not None else load_backbone(backbone, device=device)
        cfg = predictor.cfg
        if bb.f0_channels != cfg.f0_dim or bb.latent_channels != cfg.z_dim:
            raise ModelError(f"backbone {backbone!r} gives {bb.f0_channels} F0 / {bb.latent_channels} Z channels, "
                             f"preset {cfg.name!r} expects {cfg.f0_dim} / {cfg.z_dim}")
        extractor = extractor or FeatureExtractor(bb, cache_dir=cache_dir)
        return cls(predictor, extractor, None if decoder_only else (merge or MergeConfig()), str(path))

    @property
    def backbone(self):
        return self.extractor.backbone

    def predict(self, ovoxel, name, category, T_world_obj=None, surface="auto", gt=None, frames=None) -> ArticulatedObject:
        from funart.model.adapters import tokens_from_features
        from funart.model.ensemble import merge_predictions
        from funart.model.assemble import empty_object

        predictor = self.predictor
        if len(ovoxel) < predictor.config.min_voxels:
            return empty_object(name, category, f"too few voxels: {len(ovoxel)} < {predictor.config.min_voxels}", T_world_obj)
        feats = self.extractor(ovoxel)  # features depend on the cells only, not on tau
        obj = predictor.predict(tokens_from_features(feats, ovoxel.canonical), name, category, T_world_obj, frames)
        if self.merge is not None:
            rules = RulesMethod().predict(ovoxel, name, category, T_world_obj, surface)
            obj = merge_predictions(obj, rules, self.merge, predictor.config.min_score)
        if obj.extras.get("prediction", {}).get("status") == "ok":
            obj.extras["prediction"]["voxel_size_m"] = float(ovoxel.voxel_size_m)  # the resolution of the masks' geometry
        return obj

    def describe(self) -> dict:
        return {"name": self.name, "weights": self.weights, "preset": self.predictor.cfg.name, "backbone": self.backbone.describe(),
                "min_score": self.predictor.config.min_score,
                "superpoints": None if self.predictor.config.superpoints is None else asdict(self.predictor.config.superpoints),
                "merge": None if self.merge is None else asdict(self.merge)}


class RulesMethod:
    """The training-free geometric rules alone (``funart.model.rules``)."""

    name = "geometric"

    def __init__(self, config=None):
        from funart.model.rules import GeometricConfig

        self.config = config or GeometricConfig()

    def predict(self, ovoxel, name, category, T_world_obj=None, surface="auto", gt=None) -> ArticulatedObject:
        from funart.model.rules import predict_geometric

        return predict_geometric(ovoxel, name, category, T_world_obj, config=replace(self.config, surface=surface))

    def describe(self) -> dict:
        return {"name": self.name, "config": asdict(self.config)}
