"""Helpers shared by the benchmark scripts (run them as ``python benchmarks/bench_<stage>.py``)."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def git_sha() -> str:
    """Short commit of the checkout the benchmark ran on ("unknown" outside git)."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True, check=True).stdout.strip()
    except Exception:
        return "unknown"


def timed(fn: Callable[[], object], repeats: int, warmup: int) -> list[float]:
    """Call ``fn`` ``warmup`` times untimed, then ``repeats`` times; the wall-clock seconds of each timed call."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out
