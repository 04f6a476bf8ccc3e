"""Baselines scored by the same converter and evaluator as the FunArt model.

- ``geometric``: the training-free geometric rules alone (``funart.model.rules``, which ship inside
  ``funart predict``; re-exported here under the name ``benchmarks/accuracy.py --method
  geometric`` uses);
- ``oracle``: ground truth written as a prediction (the scoring path's self-check and the
  ceiling a reconstruction allows).

The learned ablations (FunUSD-style encoder, F0-only features, ...) are configurations of the
training pipeline, run by ``benchmarks/ablations.py``.
"""

from funart.baselines.oracle import oracle_prediction
from funart.model.rules import GeometricConfig, predict_geometric

__all__ = ["GeometricConfig", "oracle_prediction", "predict_geometric"]
