"""Run CoACD on a list of meshes in one child process, with a per-mesh safety timeout.

The child (``funart.export._coacd_worker``) runs the meshes in order and writes each result as
it finishes, and dies with this process (``PR_SET_PDEATHSIG``). When mesh k crashes it (e.g.
exit -11, a segfault on self-intersecting input) or runs past ``timeout_s``, mesh k is reported
as failed and a fresh child goes on with the meshes after it, so one bad mesh costs only its own
result. The timeout is a safety net: the callers bound CoACD's work by the size of its input,
so on a normal run it never fires, however loaded the machine.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

log = logging.getLogger(__name__)

# The worker command, a module-level hook so tests can point it at a crashing process.
WORKER_COMMAND: tuple[str, ...] = (sys.executable, "-m", "funart.export._coacd_worker")
POLL_S = 0.05


class CoacdFailure(Exception):
    """CoACD timed out, crashed or returned nothing; ``reason`` is timeout / crash / empty."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"CoACD {reason}: {detail}")
        self.reason = reason


def _read_result(path: Path) -> list[np.ndarray] | CoacdFailure:
    with np.load(path, allow_pickle=False) as out:
        vertices, counts = out["vertices"], out["vertex_counts"]
    if len(counts) == 0:
        return CoacdFailure("empty", "no hulls returned")
    return np.split(vertices, np.cumsum(counts)[:-1])


def _write_job(path: Path, meshes: list[trimesh.Trimesh], params: list[dict], todo: list[int]) -> None:
    arrays = {"params": np.array(json.dumps(params)), "todo": np.array(todo, dtype=np.int64)}
    for k in todo:
        arrays[f"vertices_{k}"] = np.asarray(meshes[k].vertices, dtype=np.float64)
        arrays[f"faces_{k}"] = np.asarray(meshes[k].faces, dtype=np.int32)
    np.savez(path, **arrays)


def start_worker(job: Path, out_dir: Path, stderr_path: Path) -> subprocess.Popen:
    """Start the CoACD worker on ``job`` (one OpenMP thread: the result must not depend on timing)."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    with open(stderr_path, "wb") as err:
        return subprocess.Popen([*WORKER_COMMAND, str(job), str(out_dir), str(os.getpid())], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=err, env=env)


def _stderr_tail(path: Path) -> str:
    try:
        lines = path.read_bytes().decode(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return lines[-1][:200] if lines else ""


def run_coacd_batch(meshes: list[trimesh.Trimesh], params: list[dict], timeout_s: float) -> list[list[np.ndarray] | CoacdFailure]:
    """CoACD on each mesh: per mesh, one (V_i, 3) vertex array per hull, or a CoacdFailure.

    ``params[k]`` are the ``coacd.run_coacd`` keyword arguments of ``meshes[k]``; ``timeout_s``
    bounds the wall time of each mesh (counted from the end of the previous one).
    """
    results: list[list[np.ndarray] | CoacdFailure | None] = [None] * len(meshes)
    with tempfile.TemporaryDirectory(prefix="funart_coacd_") as tmp:
        tmp_path = Path(tmp)
        todo = list(range(len(meshes)))
        attempt = 0
        while todo:
            attempt += 1
            job, out = tmp_path / f"job{attempt}.npz", tmp_path / f"out{attempt}"
            out.mkdir()
            _write_job(job, meshes, params, todo)
            stderr_path = tmp_path / f"stderr{attempt}.txt"
            proc = start_worker(job, out, stderr_path)
            started = time.monotonic()
            try:
                while True:
                    done = [k for k in todo if (out / f"{k}.npz").is_file()]
                    for k in done:
                        results[k] = _read_result(out / f"{k}.npz")
                        todo.remove(k)
                        started = time.monotonic()
                    rc = proc.poll()
                    if rc is not None:
                        for k in [k for k in todo if (out / f"{k}.npz").is_file()]:
                            results[k] = _read_result(out / f"{k}.npz")
                            todo.remove(k)
                        if todo:  # the worker died on the first mesh it had not finished
                            detail = f"worker exited with code {rc} {_stderr_tail(stderr_path)}".strip()
                            results[todo.pop(0)] = CoacdFailure("crash", detail)
                        break
                    if time.monotonic() - started > timeout_s:
                        proc.kill()
                        proc.wait()
                        log.warning("CoACD ran past the %g s safety timeout on one mesh; killed it", timeout_s)
                        results[todo.pop(0)] = CoacdFailure("timeout", f"no result within {timeout_s:g} s")
                        break
                    time.sleep(POLL_S)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
    return results  # type: ignore[return-value]
