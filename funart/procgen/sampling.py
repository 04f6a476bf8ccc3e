"""Small helpers for sampling generator parameters and recording them as JSON."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np


def deg(rng: np.random.Generator, lo_deg: float, hi_deg: float) -> float:
    """A uniform angle in [lo_deg, hi_deg], returned in radians."""
    return math.radians(float(rng.uniform(lo_deg, hi_deg)))


def uni(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def choice(rng: np.random.Generator, options, p=None):
    """One element of ``options`` (any sequence; probabilities ``p`` are normalised)."""
    options = list(options)
    if p is not None:
        p = np.asarray(p, dtype=np.float64)
        p = p / p.sum()
    return options[int(rng.choice(len(options), p=p))]


def to_jsonable(value: Any) -> Any:
    """Dataclasses, tuples, numpy scalars and arrays -> plain JSON types (floats rounded to 1e-9)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return round(float(value), 9)
    return value
