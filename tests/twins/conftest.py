"""The twin pair every format test uses: one procedural cabinet with a drawer exported twice by
``funart.export.bundle.export_scene``, with convex collision parts (CoACD, cached in pytest's
cache folder like the export tests) and with each body's whole visual mesh as its collision."""

from __future__ import annotations

from pathlib import Path

import pytest

@pytest.fixture(scope="session")
def coacd_cache(request, tmp_path_factory) -> Path:
    cache = getattr(request.config, "cache", None)  # absent under -p no:cacheprovider
    return Path(cache.mkdir("funart_coacd")) if cache is not None else tmp_path_factory.mktemp("funart_coacd")


@pytest.fixture(scope="session")
def twin_pair(tmp_path_factory, coacd_cache) -> dict[str, Path]:
    """{"convex": export folder, "whole": export folder} of procedural nightstand 0 (one drawer)."""
    from funart.export.bundle import export_scene
    from funart.export.collision import FAST_CONFIG, CollisionResult, SceneCollision, decompose_scene
    from funart.procgen import generate_object
    from funart.scene import single_object_scene

    scene = single_object_scene(generate_object("nightstand", 0, name="ns"))
    convex = decompose_scene(scene, FAST_CONFIG, cache_dir=coacd_cache, progress=False)
    obj = scene.objects[0]
    whole = SceneCollision({(obj.name, body): CollisionResult([obj.base_mesh if body == "base" else obj.part(body).mesh], "none")
                            for _, body in convex.results})
    root = tmp_path_factory.mktemp("twin_pair")
    out = {}
    for name, collision in (("convex", convex), ("whole", whole)):
        export_scene(scene, collision, root / name, validate=False, agreement=False)
        out[name] = root / name
    return out
