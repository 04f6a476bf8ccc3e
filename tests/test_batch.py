"""Batch mode on a real process pool (and on Ray where it is installed)."""

from __future__ import annotations

import importlib.util
import json

import pytest

from funart.batch import run_batch
from funart.cli import main
from funart.errors import ConfigError, InputError


def _square(item: dict) -> dict:
    if item["x"] < 0:
        raise InputError(f"negative input {item['x']}")
    return {"y": item["x"] ** 2}


def test_process_pool_keeps_order_and_failures():
    results = run_batch(_square, [{"x": i} for i in (3, -1, 2, 5)], workers=2, backend="process")
    assert [r.index for r in results] == [0, 1, 2, 3]
    assert [r.status for r in results] == ["ok", "failed", "ok", "ok"]
    assert [r.output.get("y") for r in results] == [9, None, 4, 25]
    assert "negative input -1" in results[1].error


def test_bad_backend_and_task():
    with pytest.raises(ConfigError, match="Available tasks"):
        run_batch("nope", [{}])
    with pytest.raises(ConfigError, match="backend"):
        run_batch(_square, [{"x": 1}], backend="slurm")


@pytest.mark.skipif(importlib.util.find_spec("ray") is not None, reason="Ray is installed: the missing-Ray message does not apply")
def test_ray_backend_without_ray_says_how_to_install():
    with pytest.raises(ConfigError, match="pip install"):
        run_batch(_square, [{"x": 1}], backend="ray")


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="Ray not installed (optional extra funart[ray])")
def test_ray_backend_runs_the_same_tasks():
    results = run_batch(_square, [{"x": i} for i in range(4)], workers=2, backend="ray")
    assert [r.output["y"] for r in results] == [0, 1, 4, 9]


def test_batch_capture_cli_on_generated_scenes(tmp_path, capsys):
    from funart.procgen import generate_object
    from funart.scene import Room, SceneGraph, save_scene

    for i in range(2):
        obj = generate_object("nightstand", i, name="ns0")
        obj.T_world_obj[:3, 3] = [1.0, 1.0, 0.0]
        save_scene(SceneGraph(f"s{i}", [obj], room=Room(2.5, 2.5)), tmp_path / "scenes" / f"s{i}")
    code = main(["batch", "capture", str(tmp_path / "scenes"), "--out", str(tmp_path / "seqs"), "--workers", "2", "--frames", "3", "--width", "32", "--height", "24"])
    assert code == 0
    report = json.loads((tmp_path / "seqs" / "batch_report.json").read_text())
    assert report["ok"] == 2
    assert (tmp_path / "seqs" / "s0" / "sequence.json").is_file() and (tmp_path / "seqs" / "s1" / "sequence.json").is_file()
    capsys.readouterr()
