"""The CoACD hull cache: timeouts cached with their timeout, keys stable across save/load, old entries.

All with the real CoACD worker. Where a test must show that CoACD did *not* run, it points
``WORKER_COMMAND`` at a process that dies of SIGSEGV: any CoACD call would then come back as a
"crash" fallback, so a result without one (and ``cached`` True) came from the cache.
"""

from __future__ import annotations

import hashlib
import json
import logging
import sys
from dataclasses import replace

import numpy as np
import trimesh

from funart.export import collision as col
from funart.export.collision import FAST_CONFIG, cache_key, decompose_mesh, decompose_scene
from funart.export.fixtures import box, demo_cabinet
from funart.fsio import npz_bytes
from funart.scene import Joint, Part, load_scene, save_scene, single_object_scene
from funart.scene.objects import ArticulatedObject

CRASH = (sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)")


def _same_hulls(a, b) -> bool:
    return len(a.hulls) == len(b.hulls) and all(np.array_equal(x.vertices, y.vertices) for x, y in zip(a.hulls, b.hulls))


def test_timeout_is_reused_up_to_its_timeout_and_retried_above_it(tmp_path, monkeypatch, caplog):
    # two disjoint boxes: CoACD gives their 2 hulls in well under a second, so does the fallback
    mesh = trimesh.util.concatenate([box((0, 0, 0), (0.1, 0.1, 0.1)), box((0.3, 0, 0), (0.4, 0.1, 0.2))])
    real_worker = col.WORKER_COMMAND
    short = replace(FAST_CONFIG, timeout_s=0.01)  # the worker cannot even import CoACD in 10 ms
    first = decompose_mesh(mesh, short, cache_dir=tmp_path)
    assert first.coacd_failure == "timeout" and first.coacd_timeout_s == 0.01 and not first.cached
    assert first.method == "fallback_hull" and len(first.hulls) == 2
    assert "CoACD timeout: no result within 0.01 s" in first.warnings[0]
    assert len(list(tmp_path.glob("*.npz"))) == 1

    # timeout_s <= the recorded one: the recorded failure comes from the cache, CoACD does not run
    monkeypatch.setattr(col, "WORKER_COMMAND", CRASH)
    for timeout in (0.01, 0.005):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger=col.__name__):
            hit = decompose_mesh(mesh, replace(short, timeout_s=timeout), cache_dir=tmp_path)
        assert hit.cached and hit.method == first.method and _same_hulls(hit, first)
        assert hit.coacd_failure == "timeout" and hit.coacd_timeout_s == 0.01
        assert hit.warnings[: len(first.warnings)] == first.warnings  # the same reported reason
        assert len(hit.warnings) == len(first.warnings) + 1 and "cached CoACD timeout at 0.01 s" in hit.warnings[-1]
        assert not any("crash" in w for w in hit.warnings)
        assert any("cached CoACD timeout at 0.01 s" in r.getMessage() for r in caplog.records)

    # a larger timeout reruns CoACD: it times out again, at 0.02 s, which the entry now records
    monkeypatch.setattr(col, "WORKER_COMMAND", real_worker)
    again = decompose_mesh(mesh, replace(short, timeout_s=0.02), cache_dir=tmp_path)
    assert not again.cached and again.coacd_failure == "timeout" and again.coacd_timeout_s == 0.02
    assert "no result within 0.02 s" in again.warnings[0]
    monkeypatch.setattr(col, "WORKER_COMMAND", CRASH)
    hit = decompose_mesh(mesh, replace(short, timeout_s=0.015), cache_dir=tmp_path)
    assert hit.cached and hit.coacd_timeout_s == 0.02

    # enough time: CoACD succeeds, and its result replaces the timeout for every timeout_s
    monkeypatch.setattr(col, "WORKER_COMMAND", real_worker)
    ok = decompose_mesh(mesh, FAST_CONFIG, cache_dir=tmp_path)
    assert not ok.cached and ok.method == "coacd" and ok.coacd_failure is None and len(ok.hulls) == 2
    monkeypatch.setattr(col, "WORKER_COMMAND", CRASH)
    hit = decompose_mesh(mesh, short, cache_dir=tmp_path)
    assert hit.cached and hit.method == "coacd" and hit.coacd_failure is None and _same_hulls(hit, ok)
    assert hit.warnings == ok.warnings
    assert len(list(tmp_path.glob("*.npz"))) == 1  # one key whatever timeout_s


def test_a_crash_is_reused_whatever_the_timeout(tmp_path, monkeypatch):
    mesh = box((0, 0, 0), (0.2, 0.1, 0.1))
    monkeypatch.setattr(col, "WORKER_COMMAND", CRASH)
    first = decompose_mesh(mesh, FAST_CONFIG, cache_dir=tmp_path)
    assert first.coacd_failure == "crash" and first.coacd_timeout_s is None
    hit = decompose_mesh(mesh, replace(FAST_CONFIG, timeout_s=600.0), cache_dir=tmp_path)
    assert hit.cached and hit.warnings == first.warnings and _same_hulls(hit, first)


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
    assert first.cache_hits == 0 and all(r.method == "coacd" for _, r in first.items())

    loaded = load_scene(save_scene(scene, tmp_path / "scene")).objects[0]
    # the round trip really changed the vertex bytes (PLY stores float32), and nothing else
    for before, after in ((obj.base_mesh, loaded.base_mesh), (obj.part("lid").mesh, loaded.part("lid").mesh)):
        assert not np.array_equal(before.vertices, after.vertices)
        np.testing.assert_array_equal(before.vertices.astype(np.float32), after.vertices.astype(np.float32))
        np.testing.assert_array_equal(before.faces, after.faces)
        assert cache_key(before, FAST_CONFIG) == cache_key(after, FAST_CONFIG)

    monkeypatch.setattr(col, "WORKER_COMMAND", CRASH)  # a CoACD call would now come back as a crash
    second = decompose_scene(single_object_scene(loaded), FAST_CONFIG, cache_dir=cache, progress=False)
    assert second.cache_hits == len(second) == 2
    for key, result in second.items():
        assert result.method == "coacd" and not any("crash" in w for w in result.warnings), key
        assert _same_hulls(result, first[key])
    assert len(list(cache.glob("*.npz"))) == 2


def test_the_key_still_tells_different_meshes_apart():
    mesh = box((0, 0, 0), (0.1, 0.2, 0.3))
    key = cache_key(mesh, FAST_CONFIG)

    def moved(dx: float) -> str:
        v = np.array(mesh.vertices)
        v[np.argmax(v[:, 0]), 0] += dx  # x = 0.1
        return cache_key(trimesh.Trimesh(v, mesh.faces, process=False), FAST_CONFIG)

    assert moved(1e-6) != key  # a micrometre is a different mesh
    assert moved(1e-12) == key  # below float32 resolution at 0.1 m (~7e-9 m; what a scene folder keeps) is not
    flipped = trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], process=False)
    assert cache_key(flipped, FAST_CONFIG) != key
    assert cache_key(mesh, replace(FAST_CONFIG, timeout_s=1.0)) == key  # timeout_s is not part of it
    assert cache_key(mesh, replace(FAST_CONFIG, threshold=0.02)) != key


def _v1_key(mesh, config) -> str:
    """The key of cache format 1 as first written (float64 vertex bytes)."""
    h = hashlib.sha256()
    h.update(json.dumps({"format": 1, "coacd": col._coacd_version(), "config": config.cache_fields()}, sort_keys=True).encode())
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def test_entries_written_before_timeouts_were_cached_still_read(tmp_path, monkeypatch):
    door = demo_cabinet().part("door").mesh  # a manifold3d boolean: exact in float32
    assert cache_key(door, FAST_CONFIG) == _v1_key(door, FAST_CONFIG)  # old entries keep their names
    fresh = decompose_mesh(door, FAST_CONFIG, cache_dir=tmp_path)
    (path,) = tmp_path.glob("*.npz")
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"].reshape(-1)[0]))
    assert meta["format"] == col.ENTRY_FORMAT and meta["coacd_failure"] is None
    old = {"method": meta["method"], "warnings": meta["warnings"], "seconds": meta["seconds"]}  # format 1
    path.write_bytes(npz_bytes({**arrays, "meta": np.array(json.dumps(old))}))

    monkeypatch.setattr(col, "WORKER_COMMAND", CRASH)
    hit = decompose_mesh(door, replace(FAST_CONFIG, timeout_s=0.01), cache_dir=tmp_path)
    assert hit.cached and hit.method == "coacd" and hit.coacd_failure is None and _same_hulls(hit, fresh)
