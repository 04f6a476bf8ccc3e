"""Baselines scored by the same converter and evaluator as the FunArt model.

- ``geometric``: training-free planar panels + rules (doors, drawers, flaps, sliding doors, lids,
  handles) on an object's O-Voxel;
- ``oracle``: ground truth written as a prediction (the scoring path's self-check and the
  ceiling a reconstruction allows).

The learned ablations (FunUSD-style encoder, F0-only features, ...) are configurations of the
training pipeline, run by ``benchmarks/ablations.py``.
"""

from funart.baselines.geometric import GeometricConfig, predict_geometric
from funart.baselines.oracle import oracle_prediction

__all__ = ["GeometricConfig", "oracle_prediction", "predict_geometric"]
