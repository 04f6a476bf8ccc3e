"""The shared PartNet-Mobility objects through every exporter, validator and the agreement check.

One convex hull per body (thickened when planar, the exporter's own cleaning) keeps the sweep over
many objects fast; the default decomposition runs on one object (every body gets geometry that
follows it, cached and read back). Skips without ../shared.
"""

from __future__ import annotations

import numpy as np
import pytest

from funart.datasets.partnet_mobility import load_partnet_mobility
from funart.export.bundle import export_scene
from funart.export.collision import CollisionResult, SceneCollision, clean_hulls
from funart.scene import single_object_scene


def _body_hulls(scene) -> SceneCollision:
    out = SceneCollision()
    for obj in scene.objects:
        for body, mesh in [("base", obj.base_mesh)] + [(p.name, p.mesh) for p in obj.parts]:
            hulls, warnings = clean_hulls([np.asarray(mesh.convex_hull.vertices)], 1e-3) if mesh is not None else ([], [])
            out.results[(obj.name, body)] = CollisionResult(hulls, "convex", warnings)
    return out


def _check(partnet_dir, object_id, tmp_path):
    obj = load_partnet_mobility(partnet_dir / str(object_id))
    scene = single_object_scene(obj)
    report = export_scene(scene, _body_hulls(scene), tmp_path / "out")
    issues = {f: [(i.check, i.where, i.message) for i in v.issues if i.severity == "error"] for f, v in report.validation.items()}
    assert report.ok, (object_id, issues, [str(d) for d in report.agreement.disagreements])


def _ids(partnet_dir):
    return sorted(p.name for p in partnet_dir.iterdir() if (p / "mobility.urdf").is_file())


def test_a_dozen_partnet_objects_export_and_validate(partnet_dir, tmp_path):
    ids = _ids(partnet_dir)
    for i, object_id in enumerate(ids[::5]):
        _check(partnet_dir, object_id, tmp_path / str(i))


@pytest.mark.slow
def test_all_partnet_objects_export_and_validate(partnet_dir, tmp_path):
    for i, object_id in enumerate(_ids(partnet_dir)):
        _check(partnet_dir, object_id, tmp_path / str(i))


def test_a_partnet_object_gets_collision_that_follows_its_bodies(partnet_dir, tmp_path):
    # the default decomposition on real double-sided soups (what left bases without geometry)
    from funart.export.collision import CollisionConfig, decompose_scene

    obj = load_partnet_mobility(partnet_dir / "49182")
    scene = single_object_scene(obj)
    collision = decompose_scene(scene, CollisionConfig(), cache_dir=tmp_path / "cache", progress=False)
    assert collision.missing() == [] and len(collision) == 1 + len(obj.parts)
    for (_, body), result in collision.items():
        assert result.hulls and result.coacd_failure is None, (body, result.warnings)
    base = collision.results[(obj.name, "base")]
    assert base.volume < 0.5 * obj.base_mesh.convex_hull.volume  # the carcass stays hollow, not its hull
    report = export_scene(scene, collision, tmp_path / "out")
    assert report.ok and report.collision_missing == []
    again = decompose_scene(scene, CollisionConfig(), cache_dir=tmp_path / "cache", progress=False)
    assert all(r.cached and len(r.hulls) == len(collision.results[k].hulls) for k, r in again.items())


def test_every_piece_of_a_real_flap_is_one_consistently_wound_convex_volume(partnet_dir):
    # 46481's flap: a thickened sheet whose Qhull triangulation overlapped itself ("Qt" on nearly
    # coplanar corners; a directed edge used twice), which the validator rejects; clean_hull
    # joggles such a hull
    from funart.export.collision import CollisionConfig, decompose_mesh
    from funart.export.hull_check import hull_problem

    obj = load_partnet_mobility(partnet_dir / "46481")
    result = decompose_mesh(obj.part("flap1").mesh, CollisionConfig())
    assert result.hulls and [hull_problem(h) for h in result.hulls] == [None] * len(result.hulls)
