"""Checks the configs' ``__post_init__`` share, so a common constraint has one wording.

Each names the field as ``ClassName.field`` and says what was expected (a ``ConfigError``);
constraints particular to one config stay in that config.
"""

from __future__ import annotations

import math

from funart.errors import ConfigError, shown


def require_finite_non_negative(config, *names: str) -> None:
    """Every field in ``names`` is a finite number >= 0."""
    for name in names:
        v = getattr(config, name)
        if not math.isfinite(v) or v < 0:
            raise ConfigError(f"{type(config).__name__}.{name}: expected a finite value >= 0, got {shown(v)}")


def require_integers(config, low: int, *names: str) -> None:
    """Every field in ``names`` is an integer (not a bool) >= ``low``."""
    expected = "a positive integer" if low == 1 else f"an integer >= {low}"
    for name in names:
        v = getattr(config, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise ConfigError(f"{type(config).__name__}.{name}: expected {expected}, got {shown(v)}")
