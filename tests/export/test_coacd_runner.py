"""The CoACD child process: real CoACD on tiny meshes, one crash costs only its own mesh, and the
worker dies with its parent (a SIGKILLed parent leaves no orphan running CoACD)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from funart.export import coacd_runner
from funart.export.coacd_runner import CoacdFailure, run_coacd_batch
from funart.export.collision import CollisionConfig

linux_only = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")

# A stand-in worker speaking the worker's file protocol (CoACD cannot be made to crash on
# demand): mesh 1 kills the process with SIGSEGV, every other mesh gets one box hull.
FLAKY = r"""
import json, os, signal, sys
import numpy as np
job, out, parent = sys.argv[1:]
with np.load(job) as data:
    todo = [int(k) for k in data["todo"]]
for k in todo:
    if k == 1:
        os.kill(os.getpid(), signal.SIGSEGV)
    box = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    np.savez(os.path.join(out, f"{k}.npz"), vertices=box, faces=np.zeros((0, 3), np.int64),
             vertex_counts=np.array([8]), face_counts=np.array([0]))
"""


def test_real_coacd_on_tiny_meshes_in_one_child():
    ring = trimesh.creation.torus(major_radius=0.03, minor_radius=0.01, major_sections=16, minor_sections=8)
    cube = trimesh.creation.box((0.05, 0.05, 0.05))
    params = CollisionConfig().coacd_params(0.08)
    out = run_coacd_batch([ring, cube], [params, params], timeout_s=600)
    assert len(out) == 2 and all(isinstance(o, list) for o in out)
    assert len(out[0]) >= 4 and len(out[1]) == 1  # the ring is cut, the cube is its own hull
    for pts in out[0] + out[1]:
        assert pts.shape[1] == 3 and len(pts) >= 4


def test_a_crash_costs_only_its_own_mesh(monkeypatch):
    monkeypatch.setattr(coacd_runner, "WORKER_COMMAND", (sys.executable, "-c", FLAKY))
    cube = trimesh.creation.box((0.1, 0.1, 0.1))
    out = run_coacd_batch([cube, cube, cube], [{}, {}, {}], timeout_s=600)
    assert isinstance(out[0], list) and isinstance(out[2], list)
    assert isinstance(out[1], CoacdFailure) and out[1].reason == "crash" and "-11" in str(out[1])


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _running(pid: int) -> bool:
    """Alive and not a zombie (a killed orphan may wait as a zombie for a reaper)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for(predicate, limit_s: float = 120.0, step_s: float = 0.2) -> bool:
    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step_s)
    return predicate()


PARENT = r"""
import trimesh
from funart.export.coacd_runner import run_coacd_batch
from funart.export.collision import CollisionConfig
ring = trimesh.creation.torus(major_radius=0.3, minor_radius=0.1, major_sections=64, minor_sections=32)
params = CollisionConfig(threshold=0.002).coacd_params(0.8)  # a fine search: minutes of work per mesh
run_coacd_batch([ring] * 20, [params] * 20, timeout_s=3600)
"""


@linux_only
def test_the_worker_dies_when_its_parent_is_killed():
    parent = subprocess.Popen([sys.executable, "-c", PARENT])
    worker = None
    try:
        def busy_worker():
            nonlocal worker
            for pid in _children(parent.pid):
                try:
                    if "_coacd_worker" in Path(f"/proc/{pid}/cmdline").read_text() and "lib_coacd" in Path(f"/proc/{pid}/maps").read_text():
                        worker = pid
                        return True
                except OSError:
                    pass
            return False

        assert _wait_for(busy_worker), "the parent never started a CoACD worker"
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        assert _wait_for(lambda: not _running(worker), limit_s=60), f"worker {worker} outlived its killed parent"
    finally:
        if parent.poll() is None:
            parent.kill()
        if worker is not None and _running(worker):
            os.kill(worker, signal.SIGKILL)


@linux_only
def test_without_the_guard_a_child_outlives_its_killed_parent():
    # the control: a plain child process is not killed with its parent, so the test above can fail
    parent = subprocess.Popen([sys.executable, "-c", "import subprocess, time; subprocess.Popen(['sleep', '300']); time.sleep(300)"])
    child = None
    try:
        assert _wait_for(lambda: bool(_children(parent.pid)))
        (child,) = _children(parent.pid)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        time.sleep(1.0)
        assert _running(child)
    finally:
        if parent.poll() is None:
            parent.kill()
        if child is not None and _running(child):
            os.kill(child, signal.SIGKILL)


def test_a_parent_that_is_already_gone_makes_the_worker_exit(tmp_path):
    # die_with_parent checks the parent pid it was given: a wrong one means "my parent died"
    job = tmp_path / "job.npz"
    np.savez(job, params=np.array("[]"), todo=np.zeros(0, np.int64))
    proc = subprocess.run([*coacd_runner.WORKER_COMMAND, str(job), str(tmp_path), "1"], capture_output=True, timeout=600)
    assert proc.returncode == 1
