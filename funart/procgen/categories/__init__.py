"""Category generators: ``GENERATORS[name](rng) -> (ObjectBuilder, params)``.

Each generator samples all its parameters from ``rng`` first (returned as JSON-able params,
recorded in ``obj.source``) and then builds the geometry deterministically from them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from funart.procgen.builder import ObjectBuilder
from funart.procgen.categories import appliances, cabinets, fixtures, household

Generator = Callable[[np.random.Generator], tuple[ObjectBuilder, dict]]

GENERATORS: dict[str, Generator] = {
    **cabinets.GENERATORS,
    **appliances.GENERATORS,
    **fixtures.GENERATORS,
    **household.GENERATORS,
}

__all__ = ["GENERATORS", "Generator"]
