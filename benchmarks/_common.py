"""Helpers shared by the benchmark scripts (run them as ``python benchmarks/bench_<stage>.py``)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

from funart.provenance import git_sha  # noqa: E402,F401  (re-exported for the bench scripts)


def timed(fn: Callable[[], object], repeats: int, warmup: int, budget_s: float | None = None) -> list[float]:
    """Call ``fn`` ``warmup`` times untimed, then ``repeats`` times; the wall-clock seconds of each timed call.

    ``budget_s``: stop the timed calls early once this long has passed since the start (a
    pathologically slow case - e.g. 2 threads on a loaded shared CPU - keeps its first times).
    """
    t_start = time.perf_counter()
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
        if budget_s is not None and time.perf_counter() - t_start > budget_s:
            break
    return out
