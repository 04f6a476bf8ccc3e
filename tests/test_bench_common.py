"""benchmarks/_common.timed: the one timing helper of bench_export (warm-up 0), bench_model (warm-up 1) and bench_backbone (warm-up 1, 20 s budget)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from _common import timed  # noqa: E402


@pytest.mark.parametrize("warmup", [0, 1, 3])
def test_timed_runs_warmup_untimed_then_repeats(warmup):
    calls = []
    secs = timed(lambda: calls.append(1), 4, warmup=warmup)
    assert len(calls) == warmup + 4 and len(secs) == 4 and all(s >= 0 for s in secs)


def test_timed_measures_the_call():
    import time

    secs = timed(lambda: time.sleep(0.02), 2, warmup=0)
    assert all(0.015 < s < 1.0 for s in secs)


def test_warmup_is_explicit():
    with pytest.raises(TypeError):
        timed(lambda: None, 1)  # type: ignore[call-arg]


def test_budget_stops_the_timed_calls_early():
    import time

    secs = timed(lambda: time.sleep(0.02), 50, warmup=1, budget_s=0.05)
    assert 1 <= len(secs) < 50  # bench_backbone's 20 s budget, scaled down
