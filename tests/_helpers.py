"""Small builders shared by tests in several folders (``tests/`` is on sys.path through the
root conftest, so any test imports them as ``from _helpers import ...``)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import trimesh

REPO = Path(__file__).resolve().parents[1]


def benchmark_script(name: str):
    """``benchmarks/<name>.py`` imported as a module (registered so its dataclasses resolve)."""
    spec = importlib.util.spec_from_file_location(f"{name}_script", REPO / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def tiny_random_model(folder: Path) -> tuple[Path, Path]:
    """A random tiny SC-VAE (R = 32) and a random tiny-preset predictor: (backbone, weights)."""
    from funart.backbone.vae_checkpoint import export_random_tiny
    from funart.model.checkpoint import save_weights
    from funart.model.config import get_preset
    from funart.model.predictor import FunArtPredictor

    folder.mkdir(parents=True, exist_ok=True)
    bb = export_random_tiny(folder / "bb")  # seeds torch: the predictor below is seeded too
    weights = save_weights(FunArtPredictor(get_preset("tiny")), folder / "tiny.safetensors")
    return bb, Path(weights)


def box_at(extents, centre=(0, 0, 0)) -> trimesh.Trimesh:
    """An axis-aligned box of ``extents`` centred on ``centre``."""
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(centre))


def box_between(lo, hi) -> trimesh.Trimesh:
    """The axis-aligned box with corners ``lo`` and ``hi``."""
    return trimesh.creation.box(bounds=np.array([lo, hi], dtype=float))


def fused_face_map(front: np.ndarray):
    """The -y face map of a height field ``front`` ((v, u) depths, one cell per column, no
    flags): a fused front as the rules see it."""
    from funart.model.rules.facemap import face_map

    vv, uu = np.mgrid[0 : front.shape[0], 0 : front.shape[1]]
    coords = np.stack([uu.ravel(), np.zeros(front.size, dtype=np.int64), vv.ravel()], axis=1)
    grid = coords.astype(float)
    grid[:, 1] = -front.ravel()  # a -y face: depth = -y
    return face_map(coords, grid, np.zeros((len(coords), 3), dtype=bool), 64, "-y")
