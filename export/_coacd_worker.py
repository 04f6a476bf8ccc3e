"""Subprocess entry point that runs CoACD on a list of meshes: ``python -m funart.export._coacd_worker JOB OUT PARENT_PID``.

CoACD can segfault (on self-intersecting input) or run for minutes, so
``funart.export.coacd_runner`` never calls it in-process. JOB is an .npz with, per mesh k,
``vertices_k`` (V, 3) float64 and ``faces_k`` (F, 3) int32, and ``params`` (a JSON list of
``coacd.run_coacd`` keyword arguments, one dict per mesh); ``todo`` (K,) int64 lists the meshes
to run, in order. For each mesh the worker writes ``OUT/k.npz`` (atomically, as soon as it is
done): ``vertices`` (sum V_i, 3) float64, ``faces`` (sum F_i, 3) int64 with per-hull indices,
``vertex_counts`` / ``face_counts`` (H,) int64. So when mesh k crashes the process, the parent
still has every earlier result and knows which mesh killed it.

The worker dies with its parent: on Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, elsewhere a
thread that exits when the parent process is gone; and it exits at once if the parent already
died before either was in place. OpenMP runs one thread: CoACD's parallel loops collect parts in
completion order, so more threads would make the hulls depend on timing.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time

import numpy as np


def die_with_parent(parent_pid: int) -> None:
    """Arrange to be killed when process ``parent_pid`` (our parent) exits."""
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
    else:

        def watch() -> None:
            while os.getppid() == parent_pid:
                time.sleep(0.5)
            os._exit(1)

        threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before the guard was set
        os._exit(1)


def _save(path: str, parts: list) -> None:
    verts = [np.asarray(v, dtype=np.float64).reshape(-1, 3) for v, _ in parts]
    tris = [np.asarray(f, dtype=np.int64).reshape(-1, 3) for _, f in parts]
    tmp = f"{path}.tmp.npz"
    np.savez(
        tmp,
        vertices=np.concatenate(verts) if verts else np.zeros((0, 3)),
        faces=np.concatenate(tris) if tris else np.zeros((0, 3), np.int64),
        vertex_counts=np.array([len(v) for v in verts], dtype=np.int64),
        face_counts=np.array([len(f) for f in tris], dtype=np.int64),
    )
    os.replace(tmp, path)


def main(argv: list[str]) -> int:
    job, out_dir, parent = argv
    die_with_parent(int(parent))
    import coacd

    coacd.set_log_level("error")
    with np.load(job, allow_pickle=False) as data:
        params = json.loads(str(data["params"]))
        todo = [int(k) for k in data["todo"]]
        meshes = {k: (np.ascontiguousarray(data[f"vertices_{k}"], dtype=np.float64), np.ascontiguousarray(data[f"faces_{k}"], dtype=np.int32)) for k in todo}
    for k in todo:
        vertices, faces = meshes[k]
        parts = coacd.run_coacd(coacd.Mesh(vertices, faces), **params[k])
        _save(os.path.join(out_dir, f"{k}.npz"), parts)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
