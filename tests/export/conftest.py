"""Fixtures of the export tests: the demo cabinet and scene, and their CoACD hulls.

The hulls of the default (tight) configuration take ~12 s cold on 2 cores; they are cached in
pytest's cache folder (keyed by mesh and config hash, so a stale entry is never reused).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from funart.export.collision import FAST_CONFIG, CollisionConfig, decompose_scene
from funart.export.fixtures import demo_cabinet, demo_scene
from funart.scene import single_object_scene


@pytest.fixture(scope="session")
def coacd_cache(request, tmp_path_factory) -> Path:
    cache = getattr(request.config, "cache", None)  # absent under -p no:cacheprovider
    return Path(cache.mkdir("funart_coacd")) if cache is not None else tmp_path_factory.mktemp("funart_coacd")


@pytest.fixture(scope="session")
def cabinet_scene():
    return single_object_scene(demo_cabinet())


@pytest.fixture(scope="session")
def room_scene():
    return demo_scene()


@pytest.fixture(scope="session")
def cabinet_collision(cabinet_scene, coacd_cache):
    """Tight hulls (the default configuration) of the demo cabinet."""
    return decompose_scene(cabinet_scene, CollisionConfig(), cache_dir=coacd_cache, progress=False)


@pytest.fixture(scope="session")
def room_collision(room_scene, coacd_cache):
    """Fast hulls of the demo room scene (the drawer may touch its carcass by ~1 mm)."""
    return decompose_scene(room_scene, FAST_CONFIG, cache_dir=coacd_cache, progress=False)


def hull_collision(scene):
    """Collision of objects made of boxes without CoACD: the convex hull of each component."""
    from funart.export.collision import CollisionResult, SceneCollision

    out = SceneCollision()
    for obj in scene.objects:
        bodies = [("base", obj.base_mesh)] + [(p.name, p.mesh) for p in obj.parts]
        for body, mesh in bodies:
            hulls = [c.convex_hull for c in mesh.split(only_watertight=False)] if mesh is not None else []
            out.results[(obj.name, body)] = CollisionResult(hulls, "convex")
    return out
