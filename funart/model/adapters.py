"""Adapters from other stages' types to the model's input (duck-typed: no import of their code).

``tokens_from_features`` reads a ``funart.backbone.BackboneFeatures`` (fields z, z_positions,
f0, f0_positions; canonical frame, F0 row i = O-Voxel row i) and the O-Voxel's Canonicalization.
"""

from __future__ import annotations

from funart.errors import ModelError, listed
from funart.geometry import Canonicalization
from funart.model.tokens import ObjectTokens


def tokens_from_features(features, canon: Canonicalization | None, meta: dict | None = None) -> ObjectTokens:
    """ObjectTokens from backbone features; masks are propagated to the F0 rows (= O-Voxel rows)."""
    missing = [f for f in ("z", "z_positions", "f0", "f0_positions") if not hasattr(features, f)]
    if missing:
        raise ModelError(f"tokens_from_features: {type(features).__name__} has no fields {listed(missing)} (expected BackboneFeatures)")
    return ObjectTokens(features.f0, features.f0_positions, features.z, features.z_positions, canon=canon, meta=dict(meta or {}))
