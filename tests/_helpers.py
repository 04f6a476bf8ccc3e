"""Small mesh builders shared by tests in several folders (``tests/`` is on sys.path through the
root conftest, so any test imports them as ``from _helpers import ...``)."""

from __future__ import annotations

import numpy as np
import trimesh


def box_at(extents, centre=(0, 0, 0)) -> trimesh.Trimesh:
    """An axis-aligned box of ``extents`` centred on ``centre``."""
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(centre))


def box_between(lo, hi) -> trimesh.Trimesh:
    """The axis-aligned box with corners ``lo`` and ``hi``."""
    return trimesh.creation.box(bounds=np.array([lo, hi], dtype=float))
