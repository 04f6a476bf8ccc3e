"""``generate_object``: one procedural articulated object of a category from a seed."""

from __future__ import annotations

import logging

import numpy as np

from funart.errors import ConfigError, listed
from funart.procgen.categories import GENERATORS
from funart.scene.objects import ArticulatedObject, check_name

log = logging.getLogger(__name__)

GENERATOR_NAME = "funart.procgen"
GENERATOR_VERSION = 2
"""Version of what the generator outputs (2: knobs, buttons and rockers are FIEs with a joint, not
parts). Recorded in ``obj.source`` and in the benchmark split files."""
RNG_STREAM = 1
"""Seeds the sampling stream with the seed; kept at 1 while every category draws the same random
numbers in the same order, so a seed keeps its shape across output versions (version 2 changed
only how the same solids are labelled and grouped)."""
CATEGORIES: tuple[str, ...] = tuple(GENERATORS)


def _seed_of(seed: int | np.random.Generator) -> int:
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(0, 2**31 - 1))
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
        raise ConfigError(f"generate_object: seed must be a non-negative int or a numpy Generator, got {seed!r}")
    return int(seed)


def generate_object(category: str, seed: int | np.random.Generator, name: str | None = None) -> ArticulatedObject:
    """A procedural articulated object of ``category`` (object frame: m, Z up, front -Y, footprint
    centred on the origin, bottom at z = 0), closed (all joints at q = 0).

    seed: an int, or a Generator from which an int seed is drawn; the int is recorded in
    ``obj.source["seed"]`` and regenerates the same object (same mesh bytes, same joints).
    """
    if category not in GENERATORS:
        raise ConfigError(f"generate_object: unknown category {category!r}. Available categories: {listed(CATEGORIES)}")
    seed_int = _seed_of(seed)
    name = check_name(name or category, "generate_object.name")
    rng = np.random.default_rng([seed_int, RNG_STREAM])
    builder, params = GENERATORS[category](rng)
    source = {"generator": GENERATOR_NAME, "version": GENERATOR_VERSION, "category": category, "seed": seed_int, "params": params}
    obj = builder.build(name, source)
    log.debug("generated %s seed %d: %d parts", category, seed_int, len(obj.parts))
    return obj
