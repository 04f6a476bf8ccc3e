"""The FunArt part predictor: a query-based decoder over frozen backbone features.

Modules (one per concept): ``config`` (presets, device), ``tokens`` (input type, farthest-point
sampling), ``layers`` / ``decoder`` / ``heads`` / ``predictor`` (the network), ``outputs`` (typed
outputs), ``targets`` (ground truth), ``losses`` (weights + loss / cost functions), ``matcher``,
``criterion``, ``checkpoint`` (weights on disk), ``decoding`` (outputs -> kept queries), ``masks``
(mask NMS, propagation, FIE ownership), ``assemble`` and ``labelling`` (scene graph), ``inference``
(``PartPredictor``), ``rules`` (the training-free geometric rules), ``ensemble`` (merging the
decoder's parts with the rules'), ``pipeline`` (O-Voxel / scene / map -> prediction).

Names are re-exported lazily so importing ``funart.model.config`` does not import torch.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "CLASS_NAMES": "config",
    "FINE_LABELS": "config",
    "ModelConfig": "config",
    "PRESETS": "config",
    "get_preset": "config",
    "resolve_device": "config",
    "ObjectTokens": "tokens",
    "SelectedTokens": "tokens",
    "TokenBatch": "tokens",
    "collate_tokens": "tokens",
    "farthest_point_sampling": "tokens",
    "select_tokens": "tokens",
    "FunArtPredictor": "predictor",
    "PredictorOutput": "outputs",
    "StageOutput": "outputs",
    "InstanceTargets": "targets",
    "ObjectTargets": "targets",
    "object_targets": "targets",
    "LossWeights": "losses",
    "HungarianMatcher": "matcher",
    "Criterion": "criterion",
    "LossTerms": "criterion",
    "load_weights": "checkpoint",
    "save_weights": "checkpoint",
    "HeadLabeller": "labelling",
    "LabelFrame": "labelling",
    "LabelRequest": "labelling",
    "Labeller": "labelling",
    "InferenceConfig": "decoding",
    "PartPredictor": "inference",
    "assemble_object": "assemble",
    "decode_queries": "decoding",
    "MergeConfig": "ensemble",
    "merge_predictions": "ensemble",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
