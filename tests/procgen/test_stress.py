"""Many seeds per category and several full scenes (slow: FUNART_SLOW=1)."""

from __future__ import annotations

import pytest

from funart.procgen import CATEGORIES, generate_object, generate_scene
from funart.procgen.composer import unexpected_rest_contacts

from . import test_objects as T

CHECKS = (T.test_structure_and_labels, T.test_meshes_closed, T.test_fie_regions, T.test_no_overlap_at_rest,
          T.test_parts_move_freely_over_their_range, T.test_wrong_joints_collide)


@pytest.mark.slow
@pytest.mark.parametrize("category", CATEGORIES)
def test_many_seeds(category):
    for seed in range(100, 130):
        obj = generate_object(category, seed)
        for check in CHECKS:
            check(obj)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10, 16))
def test_default_scenes(seed):
    scene = generate_scene(seed)
    assert scene.objects and not unexpected_rest_contacts(scene)
    for obj in scene.objects:
        for part in obj.parts:
            if part.joint.limits is not None:
                lo, hi = part.free_range
                assert part.joint.lower <= lo <= 0.0 <= hi <= part.joint.upper
