"""Helpers shared by the benchmark scripts (run them as ``python benchmarks/bench_<stage>.py``)."""

from __future__ import annotations

import ast
import dataclasses
import sys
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


def inference_config(items: list[str], **defaults):
    """A ``funart.model.decoding.InferenceConfig`` from ``FIELD=VALUE`` items over ``defaults``
    (``min_score`` 0 unless given: the protocol ranks every query). Values are Python literals
    (``None``, numbers, dicts) or else strings; a bad field is an InputError naming it."""
    from funart.errors import InputError, listed, shown
    from funart.model.decoding import InferenceConfig

    fields = {f.name for f in dataclasses.fields(InferenceConfig)}
    values: dict = {"min_score": 0.0, **defaults}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in fields:
            raise InputError(f"--inference {shown(item)}: expected FIELD=VALUE with FIELD one of {listed(sorted(fields))}")
        try:
            values[name] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            values[name] = text
    return InferenceConfig(**values)


def one_line_errors(script: str, main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """``main(argv)``, with a FunArtError printed as one ``script: message`` line on stderr (exit 2), as ``funart`` does."""
    from funart.errors import FunArtError

    try:
        return main(argv)
    except FunArtError as exc:
        print(f"{script}: {exc}", file=sys.stderr)
        return 2
