"""Batch mode: the same task functions over many inputs, on a local process pool or on Ray.

A task is a plain top-level function ``fn(item: dict) -> dict`` (picklable, so it runs in a
worker process or as a Ray remote function unchanged); ``run_batch`` maps it over items and
collects one ``TaskResult`` per item, in input order, failures included (a failed item never
stops the batch). There is no scheduler of our own: ``concurrent.futures`` or Ray do that.
"""

from __future__ import annotations

import logging
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

from funart.errors import ConfigError, FunArtError

log = logging.getLogger(__name__)
Backend = Literal["process", "ray", "serial"]


@dataclass
class TaskResult:
    index: int
    item: dict
    status: str  # ok | failed
    seconds: float
    output: dict = field(default_factory=dict)
    error: str | None = None


def run_task(item: dict) -> dict:
    """``funart run`` on one sequence: item = {"sequence", "out", "config": RunConfig fields}."""
    from funart.pipeline import RunConfig, run_pipeline

    result = run_pipeline(item["sequence"], item["out"], RunConfig(**{**item.get("config", {}), "progress": False}))
    if result.status != "ok":
        raise FunArtError(f"{item['sequence']}: {result.error}")
    return {"report": str(result.report_html), "parts": result.report.get("num_movable_parts", 0)}


def capture_task(item: dict) -> dict:
    """Virtual capture of one scene folder: item = {"scene", "out", "config": CaptureConfig fields}."""
    from funart.capture import CaptureConfig, capture_to_disk
    from funart.scene import load_scene

    path = capture_to_disk(load_scene(item["scene"]), item["out"], CaptureConfig(**item.get("config", {})))
    return {"sequence": str(path)}


def generate_task(item: dict) -> dict:
    """One procedural scene (and optionally its capture): item = {"seed", "out", "objects", "capture": {...} | None}."""
    from funart.procgen import generate_scene
    from funart.scene import save_scene

    out = Path(item["out"])
    scene = generate_scene(int(item["seed"]), n_objects=item.get("objects"))
    save_scene(scene, out / "ground_truth")
    result = {"scene": str(out / "ground_truth"), "objects": len(scene.objects)}
    if item.get("capture") is not None:
        from funart.capture import CaptureConfig, capture_to_disk

        capture_to_disk(scene, out / "sequence", CaptureConfig(**{"seed": int(item["seed"]), **item["capture"]}))
        result["sequence"] = str(out / "sequence")
    return result


TASKS: dict[str, Callable[[dict], dict]] = {"run": run_task, "capture": capture_task, "generate": generate_task}


def _call(fn: Callable[[dict], dict], index: int, item: dict) -> TaskResult:
    t0 = time.perf_counter()
    try:
        return TaskResult(index, item, "ok", time.perf_counter() - t0, fn(item))
    except FunArtError as exc:
        return TaskResult(index, item, "failed", time.perf_counter() - t0, error=str(exc))
    except Exception as exc:  # a bug in one item must not kill the batch: keep the traceback
        return TaskResult(index, item, "failed", time.perf_counter() - t0, error=f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}")


def run_batch(
    task: str | Callable[[dict], dict],
    items: Sequence[dict],
    workers: int = 2,
    backend: Backend = "process",
    on_result: Callable[[TaskResult], None] | None = None,
) -> list[TaskResult]:
    """Run ``task`` over ``items``; results in input order. backend "ray" needs ``pip install ray``
    and uses an existing cluster when RAY_ADDRESS is set (``ray.init`` default behaviour)."""
    fn = TASKS[task] if isinstance(task, str) and task in TASKS else task
    if isinstance(fn, str):
        raise ConfigError(f"unknown batch task {task!r}. Available tasks: {sorted(TASKS)}")
    if workers < 1:
        raise ConfigError(f"batch workers: expected >= 1, got {workers}")
    results: list[TaskResult | None] = [None] * len(items)

    def done(r: TaskResult) -> None:
        results[r.index] = r
        if on_result is not None:
            on_result(r)

    if backend == "serial" or (backend == "process" and workers == 1):
        for i, item in enumerate(items):
            done(_call(fn, i, item))
    elif backend == "process":
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(_call, fn, i, item) for i, item in enumerate(items)]
            for fut in as_completed(futures):
                done(fut.result())
    elif backend == "ray":
        try:
            import ray
        except ImportError:
            raise ConfigError("batch backend 'ray' needs Ray: pip install 'funart[ray]' (or pip install ray)") from None
        if not ray.is_initialized():
            ray.init(num_cpus=workers, ignore_reinit_error=True, log_to_driver=False)
        remote = ray.remote(_call)
        pending = {remote.remote(fn, i, item): i for i, item in enumerate(items)}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                pending.pop(ref)
                done(ray.get(ref))
    else:
        raise ConfigError(f"batch backend: {backend!r}, expected process, ray or serial")
    return [r for r in results if r is not None]


def summary(results: Sequence[TaskResult]) -> dict:
    ok = [r for r in results if r.status == "ok"]
    return {
        "items": len(results),
        "ok": len(ok),
        "failed": len(results) - len(ok),
        "seconds_total": sum(r.seconds for r in results),
        "results": [asdict(r) for r in results],
    }
