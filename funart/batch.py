"""Batch mode: one task over many inputs, on a local process pool (pebble) or on Ray.

A task is a plain top-level function ``fn(item: dict) -> dict``. An item is a small dict of
paths and settings (large inputs travel by path: an item or a result over ``MAX_MESSAGE_BYTES``
pickled is refused) and writes one output folder, ``item["out"]``, atomically and with its
manifest (``funart.manifest``). ``run_batch`` returns one ``TaskResult`` per item in input
order. A failure never stops the batch: an item that raises, whose worker dies, or that runs
past the per-item timeout is reported failed with its error while the others go on. With
``resume`` an item whose output manifest says it is done for the same task, settings and
unchanged inputs is skipped (never decided from the folder's existence). Ctrl-C stops the
workers (their atomic outputs remove their temp folders), removes what a killed worker left,
and re-raises. Scheduling is pebble's or Ray's; this module submits, watches and records.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import pickle
import signal
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import CancelledError, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

from funart.errors import ConfigError, FunArtError, listed
from funart.fsio import atomic_output_dir, remove_partial_outputs
from funart.manifest import OutputSpec, make_spec, output_context, up_to_date

log = logging.getLogger(__name__)
Backend = Literal["process", "ray", "serial"]
MAX_MESSAGE_BYTES = 64 * 1024
"""largest pickled item or result sent to / from a worker; bigger data goes through files"""
_GRACE_S = 10.0
"""how long interrupted workers get to remove their temp folders before they are killed"""
_PARENT_POLL_S = 0.5
"""how often a pool worker checks that its batch is still alive"""


@dataclass
class TaskResult:
    index: int
    item: dict
    status: str
    """ok | failed | skipped (resume: its output was already complete)"""
    seconds: float
    """the task's run time; for an item that never returned, the time since it was submitted"""
    output: dict = field(default_factory=dict)
    error: str | None = None


@dataclass(frozen=True)
class Task:
    """A batch task: its name (recorded as the command in each output's manifest), the function,
    and the item keys naming its input paths (fingerprinted in the manifest)."""

    name: str
    fn: Callable[[dict], dict]
    input_keys: tuple[str, ...] = ()

    def spec(self, item: dict) -> OutputSpec:
        config = {k: v for k, v in item.items() if k != "out"}
        return make_spec(self.name, [item[k] for k in self.input_keys], config)


@dataclass(frozen=True)
class BatchConfig:
    """How ``run_batch`` runs: backend, parallelism, per-item limits and requests."""

    backend: Backend = "process"
    workers: int = 2
    """process pool size; the CPUs of the local Ray instance when one is started"""
    timeout_s: float | None = None
    """per-item wall-clock limit, from the moment a worker starts the item"""
    resume: bool = False
    cpus_per_item: float = 1.0
    """Ray: the task's CPU request; process pool: the item's thread count (OMP, BLAS)"""
    memory_per_item: int | None = None
    """bytes; Ray: the task's memory request; process pool: caps the workers at RAM / this"""
    ray_address: str | None = None
    """an existing Ray cluster ("auto", "ray://host:10001", host:port); default: RAY_ADDRESS, else a local instance"""

    def __post_init__(self) -> None:
        if self.backend not in ("process", "ray", "serial"):
            raise ConfigError(f"batch backend: {self.backend!r}, expected process, ray or serial")
        if not isinstance(self.workers, int) or self.workers < 1:
            raise ConfigError(f"batch workers: expected an integer >= 1, got {self.workers!r}")
        if self.timeout_s is not None and not self.timeout_s > 0:
            raise ConfigError(f"batch timeout: expected seconds > 0, got {self.timeout_s!r}")
        if self.timeout_s is not None and self.backend == "serial":
            raise ConfigError("batch timeout: needs --backend process or ray (serial runs items in this process)")
        if not self.cpus_per_item > 0:
            raise ConfigError(f"batch cpus per item: expected > 0, got {self.cpus_per_item!r}")
        if self.memory_per_item is not None and self.memory_per_item <= 0:
            raise ConfigError(f"batch memory per item: expected bytes > 0, got {self.memory_per_item!r}")
        if self.ray_address is not None and self.backend != "ray":
            raise ConfigError("batch ray address: needs --backend ray")


# ------------------------------------------------------------------------------------------------
# the tasks
# ------------------------------------------------------------------------------------------------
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
    """One procedural scene and optionally its capture, in one atomic folder:
    item = {"seed", "out", "objects", "capture": CaptureConfig fields | None}."""
    from funart.procgen import generate_scene
    from funart.scene import save_scene

    out = Path(item["out"])
    scene = generate_scene(int(item["seed"]), n_objects=item.get("objects"))
    result = {"scene": str(out / "ground_truth"), "objects": len(scene.objects)}
    with atomic_output_dir(out) as tmp:
        save_scene(scene, tmp / "ground_truth")
        if item.get("capture") is not None:
            from funart.capture import CaptureConfig, capture_to_disk

            capture_to_disk(scene, tmp / "sequence", CaptureConfig(**{"seed": int(item["seed"]), **item["capture"]}))
            result["sequence"] = str(out / "sequence")
    return result


TASKS: dict[str, Task] = {
    "run": Task("run", run_task, ("sequence",)),
    "capture": Task("capture", capture_task, ("scene",)),
    "generate": Task("generate", generate_task),
}


def _as_task(task: str | Task | Callable[[dict], dict]) -> Task:
    if isinstance(task, Task):
        return task
    if isinstance(task, str):
        if task not in TASKS:
            raise ConfigError(f"unknown batch task {task!r}. Available tasks: {listed(sorted(TASKS))}")
        return TASKS[task]
    return Task(getattr(task, "__name__", "task"), task)


# ------------------------------------------------------------------------------------------------
# one item, in whichever process runs it
# ------------------------------------------------------------------------------------------------
def _call(task: Task, index: int, item: dict) -> TaskResult:
    t0 = time.perf_counter()
    try:
        with output_context(task.spec(item)):
            output = task.fn(item)
        _check_small(output, f"the result of batch item {index}")
        return TaskResult(index, item, "ok", time.perf_counter() - t0, output)
    except FunArtError as exc:
        return TaskResult(index, item, "failed", time.perf_counter() - t0, error=str(exc))
    except Exception as exc:  # a bug in one item must not kill the batch: keep the traceback
        return TaskResult(index, item, "failed", time.perf_counter() - t0, error=f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}")


def _check_small(obj: object, what: str) -> None:
    size = len(pickle.dumps(obj))
    if size > MAX_MESSAGE_BYTES:
        raise ConfigError(f"{what} is {size} bytes pickled (limit {MAX_MESSAGE_BYTES}): pass large data by path, not by value")


class _Stop(BaseException):
    """SIGTERM reached a pool worker while it ran an item (pool stopped, or the item timed out)."""


_IN_ITEM = False


def _on_sigterm(signum: int, frame) -> None:
    if _IN_ITEM:
        raise _Stop  # unwinds the item: its atomic output removes its temp folder
    os._exit(128 + signum)


def _watch_parent(parent: int) -> None:
    """Send this worker SIGTERM when process ``parent`` is gone (a SIGKILLed batch): its item
    unwinds like a stopped one instead of running on as an orphan. A thread polling the parent
    id, not PR_SET_PDEATHSIG (which fires when the spawning *thread* ends)."""
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(_PARENT_POLL_S)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="funart-parent-watch", daemon=True).start()


def _init_process_worker(threads: int, parent: int | None = None) -> None:
    """Pool worker start-up: its thread count, SIGTERM handled by ``_on_sigterm`` (pebble's own
    handler exits at once, leaving an item's temp folder behind), and death with the batch."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = str(threads)
    signal.signal(signal.SIGTERM, _on_sigterm)
    if parent is not None:
        _watch_parent(parent)


def _call_in_pool(task: Task, index: int, item: dict) -> TaskResult:
    global _IN_ITEM
    _IN_ITEM = True
    try:
        return _call(task, index, item)
    except _Stop:
        os._exit(128 + signal.SIGTERM)  # stopped: exit after the clean-up, take no further item
    finally:
        _IN_ITEM = False


# ------------------------------------------------------------------------------------------------
# the batch
# ------------------------------------------------------------------------------------------------
def run_batch(
    task: str | Task | Callable[[dict], dict],
    items: Sequence[dict],
    config: BatchConfig = BatchConfig(),
    on_result: Callable[[TaskResult], None] | None = None,
) -> list[TaskResult]:
    """Run ``task`` over ``items``; one result per item, in input order (see the module doc)."""
    task = _as_task(task)
    for i, item in enumerate(items):
        _check_small(item, f"batch item {i}")
        if config.resume and "out" not in item:
            raise ConfigError(f"batch resume: item {i} has no 'out' folder to read a manifest from")
    results: list[TaskResult | None] = [None] * len(items)

    def done(r: TaskResult) -> None:
        results[r.index] = r
        if on_result is not None:
            on_result(r)

    todo = []
    for i, item in enumerate(items):
        if config.resume:
            complete, why = up_to_date(item["out"], task.spec(item))
            if complete:
                done(TaskResult(i, item, "skipped", 0.0, {"resume": why}))
                continue
            log.info("batch item %d: running (%s)", i, why)
        if "out" in item:
            remove_partial_outputs(item["out"])  # left by a killed earlier run
        todo.append((i, item))
    try:
        if not todo:
            pass
        elif config.backend == "serial":
            for i, item in todo:
                done(_call(task, i, item))
        elif config.backend == "process":
            _run_process(task, todo, config, done)
        else:
            _run_ray(task, todo, config, done)
    except BaseException:  # Ctrl-C / stop: an item whose worker finished as the batch stopped is done, say so
        for i, item in todo:
            if results[i] is None and "out" in item and up_to_date(item["out"], task.spec(item))[0]:
                done(TaskResult(i, item, "ok", 0.0, {"note": "finished as the batch was stopped (its result never reached the batch)"}))
        raise
    return [r for r in results if r is not None]


def _lost(index: int, item: dict, t0: float, error: str) -> TaskResult:
    """A failed result for an item whose worker did not return (it died, was stopped or
    cancelled); removes the temp folder the worker may have left."""
    _remove_partials([item])
    return TaskResult(index, item, "failed", time.monotonic() - t0, error=error)


def _exit_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def _process_workers(config: BatchConfig, items: int) -> int:
    workers = min(config.workers, items)
    if config.memory_per_item:
        ram = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        fit = max(1, ram // config.memory_per_item)
        if fit < workers:
            log.warning("batch: %d workers of %d MiB each exceed this machine's RAM; running %d", workers, config.memory_per_item >> 20, fit)
            workers = int(fit)
    return workers


def _run_process(task: Task, todo: list[tuple[int, dict]], config: BatchConfig, done: Callable[[TaskResult], None]) -> None:
    """Fresh (spawned) worker processes, reused across items; pebble restarts a worker that
    died or was stopped at its item's timeout, and reports which item it was running."""
    from pebble import ProcessExpired, ProcessPool

    threads = max(1, int(config.cpus_per_item))
    pool = ProcessPool(
        max_workers=_process_workers(config, len(todo)), context=multiprocessing.get_context("spawn"),
        initializer=_init_process_worker, initargs=(threads, os.getpid()),
    )
    futures = {}
    try:
        for i, item in todo:
            futures[pool.schedule(_call_in_pool, args=(task, i, item), timeout=config.timeout_s)] = (i, item, time.monotonic())
        for fut in as_completed(futures):
            i, item, t0 = futures.pop(fut)
            try:
                done(fut.result())
            except TimeoutError:
                done(_lost(i, item, t0, f"timed out: ran past the per-item timeout of {config.timeout_s:g} s (worker stopped)"))
            except ProcessExpired as exc:
                done(_lost(i, item, t0, f"worker died ({_exit_reason(exc.exitcode)})"))
            except CancelledError:
                done(_lost(i, item, t0, "cancelled"))
            except Exception as exc:  # e.g. a task function that cannot be pickled
                done(_lost(i, item, t0, f"{type(exc).__name__}: {exc}"))
    except BaseException:
        pool.stop()  # SIGTERM: the workers' atomic outputs clean up (see _init_process_worker)
        pool.join(timeout=_GRACE_S)
        _remove_partials(item for i, item, t0 in futures.values())
        raise
    finally:
        pool.close()
        pool.join(timeout=_GRACE_S)


def _remove_partials(items) -> None:
    for item in items:
        if "out" in item:
            remove_partial_outputs(item["out"])


# ------------------------------------------------------------------------------------------------
# Ray
# ------------------------------------------------------------------------------------------------
def _import_ray():
    try:
        import ray
    except ImportError:
        raise ConfigError("batch backend 'ray' needs Ray: pip install 'funart[ray]' (or pip install ray)") from None
    return ray


def _ray_slots(ray, config: BatchConfig) -> int:
    """How many items fit on the cluster at once; refuses requests no node can ever satisfy."""
    nodes = [n.get("Resources", {}) for n in ray.nodes() if n.get("Alive")]
    requests = {"CPU": config.cpus_per_item, **({"memory": config.memory_per_item} if config.memory_per_item else {})}
    slots = 0
    for res in nodes:
        slots += int(min(res.get(k, 0) // v for k, v in requests.items()))
    if slots == 0:
        have = ", ".join(f"{k} {max((r.get(k, 0) for r in nodes), default=0):g}" for k in requests)
        raise ConfigError(f"batch: no Ray node can hold one item ({', '.join(f'{k} {v:g}' for k, v in requests.items())}); the largest node has {have}")
    return slots


_STARTED = "started"


def _call_streaming(task: Task, index: int, item: dict):
    """The Ray task: first says it has started (the per-item timeout counts from then, not
    from a queue or a worker's start-up), then returns the item's result."""
    yield _STARTED
    yield _call(task, index, item)


def check_ray_address_reachable(address: str, timeout_s: float = 10.0) -> None:
    """Fail fast on a Ray address nothing answers: ``ray.init`` retries an unreachable GCS for minutes.

    ``host:port`` and ``ray://host:port`` are probed with one TCP connect; ``auto`` / ``local`` and
    other forms are left to Ray (they name no socket to probe)."""
    import socket

    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not host or not port.isdigit():
        return
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ConfigError(f"batch: nothing answers at the Ray address {address} (TCP connect to {host}:{port}: "
                          f"{exc.strerror or type(exc).__name__}); expected a running Ray head, e.g. one started with "
                          f"'ray start --head'") from None


def _run_ray(task: Task, todo: list[tuple[int, dict]], config: BatchConfig, done: Callable[[TaskResult], None]) -> None:
    """Ray tasks without retries (a crash is the item's failure), at most as many in flight as
    the cluster has slots for; a timed-out task is cancelled by killing its worker."""
    ray = _import_ray()
    started_here = not ray.is_initialized()
    if started_here:
        address = config.ray_address or os.environ.get("RAY_ADDRESS")
        if address:
            check_ray_address_reachable(address)
        kwargs = {"address": address} if address else {"num_cpus": config.workers}
        try:
            ray.init(**kwargs, include_dashboard=False, log_to_driver=False, configure_logging=False)
        except Exception as exc:  # Ray raises plain Exception / ConnectionError here
            ray.shutdown()
            where = f"the Ray cluster at {address}" if address else "a local Ray instance"
            raise ConfigError(f"batch: could not start or reach {where}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    elif config.ray_address:
        log.warning("batch: Ray is already initialised in this process; --ray-address %s is not used", config.ray_address)
    options = {"num_cpus": config.cpus_per_item, "max_retries": 0, "num_returns": "streaming"}
    if config.memory_per_item:
        options["memory"] = config.memory_per_item
    remote = ray.remote(_call_streaming).options(**options)
    queue, pending = deque(todo), {}  # generator -> [index, item, submitted, started, timed out]
    try:
        slots = _ray_slots(ray, config)
        while queue or pending:
            while queue and len(pending) < slots:
                i, item = queue.popleft()
                pending[remote.remote(task, i, item)] = [i, item, time.monotonic(), None, False]
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
            for gen in ready:
                state = pending[gen]
                result = _ray_next(ray, gen, state, config)
                if result == _STARTED:
                    state[3] = time.monotonic()
                else:
                    del pending[gen]
                    done(result)
            if config.timeout_s is not None:
                now = time.monotonic()
                for gen, state in pending.items():
                    if state[3] is not None and not state[4] and now - state[3] > config.timeout_s:
                        ray.cancel(gen, force=True)
                        state[4] = True
    except BaseException:
        items = [state[1] for state in pending.values()]
        for force in (False, True):  # first KeyboardInterrupt inside each task (its atomic output cleans up), then kill
            for gen in pending:
                ray.cancel(gen, force=force)
            _drain(ray, pending, config)
        _remove_partials(items)
        raise
    finally:
        if started_here:
            ray.shutdown()


def _drain(ray, pending: dict, config: BatchConfig) -> None:
    """Consume cancelled tasks' messages until each has ended (or the grace time is over)."""
    deadline = time.monotonic() + _GRACE_S
    while pending and time.monotonic() < deadline:
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
        for gen in ready:
            if _ray_next(ray, gen, pending[gen], config) != _STARTED:
                del pending[gen]


def _ray_next(ray, gen, state: list, config: BatchConfig) -> TaskResult | str:
    """The next message of a task: _STARTED, its TaskResult, or a failed one saying why it has none."""
    i, item, submitted, started, timed_out = state
    t0 = started or submitted
    try:
        return ray.get(next(gen))
    except (ray.exceptions.TaskCancelledError, ray.exceptions.WorkerCrashedError) as exc:
        if timed_out:
            return _lost(i, item, t0, f"timed out: ran past the per-item timeout of {config.timeout_s:g} s (worker killed)")
        if isinstance(exc, ray.exceptions.TaskCancelledError):
            return _lost(i, item, t0, "cancelled")
        return _lost(i, item, t0, "worker died (the Ray worker process exited unexpectedly)")
    except StopIteration:
        return _lost(i, item, t0, "the Ray task ended without a result")
    except ray.exceptions.RayError as exc:  # out of memory, node died, unpicklable task, ...
        return _lost(i, item, t0, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")


def summary(results: Sequence[TaskResult]) -> dict:
    count = {s: sum(r.status == s for r in results) for s in ("ok", "failed", "skipped")}
    return {"items": len(results), **count, "seconds_total": sum(r.seconds for r in results), "results": [asdict(r) for r in results]}
