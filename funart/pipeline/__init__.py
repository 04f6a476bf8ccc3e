"""The one path from inputs to verified predictions, shared by the CLI, benchmarks and training.

- ``config``: ``RunConfig`` (``funart run``'s settings; the prediction defaults' one home),
  ``DEFAULT_WEIGHTS``;
- ``reconstruction``: ``reconstruct``, sequence -> instance map -> map instances + O-Voxels (cached), ``fit_room``;
- ``methods``: what predicts one object from its O-Voxel (``DecoderMethod``: the part decoder,
  merged with the geometric rules unless decoder-only; ``RulesMethod``: the rules alone);
- ``predict``: ``predict_instances`` / ``predict_map`` / ``predict_scene`` / ``predict_object`` /
  ``predict_ovoxel``: the only way from maps, objects or O-Voxels to predicted objects;
- ``verification``: ``verify``, a scene (+ collision) -> MuJoCo verdicts written back; ``attach_meshes``;
- ``run``: ``run_pipeline`` (``funart run``'s stages); ``report``: report.json / report.html.

Names are imported on first use, so ``import funart.pipeline`` stays light (``funart --help``).
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "RunConfig": "config", "DEFAULT_WEIGHTS": "config",
    "Reconstruction": "reconstruction", "reconstruct": "reconstruction", "fit_room": "reconstruction", "sequence_fingerprint": "reconstruction",
    "DecoderMethod": "methods", "RulesMethod": "methods", "Method": "methods",
    "ObjectPrediction": "predict", "predict_instances": "predict", "predict_map": "predict", "predict_scene": "predict",
    "predict_object": "predict", "predict_ovoxel": "predict", "world_aligned_frame": "predict",
    "Verification": "verification", "verify": "verification", "attach_meshes": "verification", "repair": "verification", "voxels_of": "verification",
    "RunResult": "run", "StageRecord": "run", "run_pipeline": "run", "print_summary": "run",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
