"""The collision cache: only complete results are stored, the key holds every parameter that can
change the result, keys survive a save/load round trip, and a bad entry is a miss, never a crash.

Where a test must show that nothing was recomputed it points the CoACD worker at a process that
dies of SIGSEGV: a CoACD call would then come back as a "crash" fallback.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from dataclasses import replace

import numpy as np
import pytest
import trimesh

from funart.export import coacd_runner, collision_cache
from funart.export.collision import FAST_CONFIG, CollisionConfig, cache_key, decompose_mesh, decompose_scene
from funart.export.collision_cache import load_entry, store_entry
from funart.export.fixtures import box
from funart.fsio import npz_bytes
from funart.scene import Joint, Part, load_scene, save_scene, single_object_scene
from funart.scene.objects import ArticulatedObject

CRASH = (sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)")


def _same_hulls(a, b) -> bool:
    return len(a.hulls) == len(b.hulls) and all(np.array_equal(x.vertices, y.vertices) for x, y in zip(a.hulls, b.hulls))


def _ring() -> trimesh.Trimesh:
    return trimesh.creation.torus(major_radius=0.03, minor_radius=0.01, major_sections=24, minor_sections=12)


def _key(mesh, config) -> str:
    return cache_key(mesh, config.cache_fields())


def test_a_failed_decomposition_is_never_cached_and_retried_next_time(tmp_path, monkeypatch):
    ring = _ring()
    monkeypatch.setattr(coacd_runner, "WORKER_COMMAND", CRASH)
    failed = decompose_mesh(ring, CollisionConfig(), cache_dir=tmp_path)
    assert failed.method == "fallback" and failed.hulls and list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    ok = decompose_mesh(ring, CollisionConfig(), cache_dir=tmp_path)  # CoACD really runs now
    assert ok.method == "coacd" and not ok.cached and len(list(tmp_path.glob("*.npz"))) == 1
    monkeypatch.setattr(coacd_runner, "WORKER_COMMAND", CRASH)
    hit = decompose_mesh(ring, CollisionConfig(timeout_s=1.0), cache_dir=tmp_path)  # any timeout: a success does not depend on it
    assert hit.cached and hit.method == "coacd" and _same_hulls(hit, ok) and hit.pieces == ok.pieces


def test_an_empty_result_is_refused_by_the_store(tmp_path):
    with pytest.raises(ValueError, match="never cached"):
        store_entry(tmp_path / "x.npz", [], {"method": "none"})
    assert list(tmp_path.iterdir()) == []


def test_the_key_holds_every_parameter_but_the_safety_timeout():
    mesh = box((0, 0, 0), (0.1, 0.2, 0.3))
    base = CollisionConfig()
    keys = {_key(mesh, base)}
    changed = {"threshold": 0.02, "max_convex_hull": 8, "resolution": 1000, "mcts_nodes": 10, "mcts_iterations": 60,
               "mcts_max_depth": 2, "merge": False, "max_hull_vertices": 32, "seed": 1, "min_thickness_m": 0.002,
               "weld_m": 1e-4, "convex_tol_m": 0.005, "coacd_max_faces": 500, "box_aligned_min": 0.8, "box_pitch_m": 0.01,
               "box_max_cells": 64, "surface_max_pieces": 100, "surface_pieces_per_m2": 64.0}
    fields = {f.name for f in dataclasses.fields(CollisionConfig)}
    # a new field must be listed here (and so be in the key), or be one that changes no entry: the safety
    # timeout (results where it fired are never cached) and the rest trimming (applied after the cache)
    after_cache = {"trim_rest_overlaps": False, "rest_overlap_tol_m": 0.004}
    assert set(changed) == fields - {"timeout_s"} - set(after_cache)
    for name, value in changed.items():
        keys.add(_key(mesh, replace(base, **{name: value})))
    assert len(keys) == len(changed) + 1
    assert _key(mesh, replace(base, timeout_s=5.0)) == _key(mesh, base)
    assert _key(mesh, replace(base, **after_cache)) == _key(mesh, base)


def test_the_key_holds_the_format_and_the_coacd_version(monkeypatch):
    mesh = box((0, 0, 0), (0.1, 0.2, 0.3))
    key = _key(mesh, FAST_CONFIG)
    monkeypatch.setattr(collision_cache, "CACHE_FORMAT", collision_cache.CACHE_FORMAT + 1)
    assert _key(mesh, FAST_CONFIG) != key
    monkeypatch.undo()
    monkeypatch.setattr(collision_cache, "coacd_version", lambda: "0.0.0")
    assert _key(mesh, FAST_CONFIG) != key


def test_the_key_still_tells_different_meshes_apart():
    mesh = box((0, 0, 0), (0.1, 0.2, 0.3))
    key = _key(mesh, FAST_CONFIG)

    def moved(dx: float) -> str:
        v = np.array(mesh.vertices)
        v[np.argmax(v[:, 0]), 0] += dx  # x = 0.1
        return _key(trimesh.Trimesh(v, mesh.faces, process=False), FAST_CONFIG)

    assert moved(1e-6) != key  # a micrometre is a different mesh
    assert moved(1e-12) == key  # below float32 resolution at 0.1 m (what a scene folder keeps) is not
    assert _key(trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], process=False), FAST_CONFIG) != key


def _write(path, vertices, faces, vcounts, fcounts, meta):
    path.write_bytes(npz_bytes({"vertices": np.asarray(vertices, float), "faces": np.asarray(faces, np.int64),
                                "vertex_counts": np.asarray(vcounts, np.int64), "face_counts": np.asarray(fcounts, np.int64),
                                "meta": np.array(json.dumps(meta))}))


def test_bad_entries_are_misses_not_crashes(tmp_path, caplog):
    mesh = box((0, 0, 0), (0.1, 0.2, 0.3))
    path = tmp_path / f"{_key(mesh, FAST_CONFIG)}.npz"
    good_meta = {"format": collision_cache.CACHE_FORMAT, "method": "convex"}
    cases = {
        "not an npz": lambda: path.write_bytes(b"not an npz"),
        # what the old cache stored after a body lost every hull: read back as a 0-vertex hull
        "an empty result": lambda: _write(path, np.zeros((0, 3)), np.zeros((0, 3)), [0], [0], good_meta),
        "a 3-vertex hull": lambda: _write(path, np.eye(3), [[0, 1, 2]], [3], [1], good_meta),
        "an old format": lambda: _write(path, box((0, 0, 0), (1, 1, 1)).vertices, box((0, 0, 0), (1, 1, 1)).faces, [8], [12],
                                        {"method": "coacd", "warnings": [], "seconds": 1.0}),
        "counts that do not match": lambda: _write(path, np.zeros((8, 3)), np.zeros((12, 3)), [9], [12], good_meta),
        "a face out of range": lambda: _write(path, np.zeros((8, 3)), np.full((12, 3), 8), [8], [12], good_meta),
    }
    for name, make in cases.items():
        make()
        caplog.clear()
        assert load_entry(path) is None, name
        assert "unusable collision cache entry" in caplog.text, name
        result = decompose_mesh(mesh, FAST_CONFIG, cache_dir=tmp_path)  # recomputed and stored over the bad entry
        assert not result.cached and result.method == "convex" and len(result.hulls) == 1, name
        assert decompose_mesh(mesh, FAST_CONFIG, cache_dir=tmp_path).cached, name


def _odd_box_object() -> ArticulatedObject:
    """A base and a lid made of boxes whose corners (0.1, 0.3, ...) are not exact in float32."""
    lid = Part("lid", "lid", Joint("revolute", axis=(1, 0, 0), origin=(0, 0.13, 0.31), lower=0, upper=1.5),
               mesh=box((-0.17, -0.13, 0.31), (0.17, 0.13, 0.33)))
    base = trimesh.util.concatenate([box((-0.17, -0.13, 0.0), (0.17, 0.13, 0.03)), box((-0.17, -0.13, 0.03), (-0.15, 0.13, 0.31))])
    return ArticulatedObject("odd", "box", base_mesh=base, parts=[lid])


def test_hulls_are_a_cache_hit_after_a_save_load_round_trip(tmp_path, monkeypatch):
    obj = _odd_box_object()
    scene = single_object_scene(obj)
    cache = tmp_path / "cache"
    first = decompose_scene(scene, FAST_CONFIG, cache_dir=cache, progress=False)
    assert first.cache_hits == 0 and all(r.hulls for _, r in first.items())

    loaded = load_scene(save_scene(scene, tmp_path / "scene")).objects[0]
    for before, after in ((obj.base_mesh, loaded.base_mesh), (obj.part("lid").mesh, loaded.part("lid").mesh)):
        assert not np.array_equal(before.vertices, after.vertices)  # PLY stores float32
        assert _key(before, FAST_CONFIG) == _key(after, FAST_CONFIG)

    monkeypatch.setattr(coacd_runner, "WORKER_COMMAND", CRASH)
    second = decompose_scene(single_object_scene(loaded), FAST_CONFIG, cache_dir=cache, progress=False)
    assert second.cache_hits == len(second) == 2
    for key, result in second.items():
        assert _same_hulls(result, first[key]) and result.method == first[key].method, key
