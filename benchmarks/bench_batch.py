"""Batch throughput: serial / process pool / Ray on the same items, and Ray's per-task overhead.

Usage: ``python benchmarks/bench_batch.py [--items 8] [--noop 200] [--workers 2] [--smoke]``

The items are real ``funart batch generate`` work: a procedural scene and its virtual capture,
each written to an atomic output folder with its manifest. Every backend starts cold the way a
user's ``funart batch`` does (the pool spawns fresh workers, Ray starts a local instance), and
times are wall clock for the whole batch, start-up included; Ray's start-up (``ray.init``) is
also reported alone. The per-task overhead is what one more no-op item (no output) adds to a
batch's wall time through ``run_batch`` in steady state (first to last result over ``--noop``
items), so start-up costs (spawning the pool, Ray's worker lease) drop out; the time to the
first result is reported apart. Everything
runs in one invocation so the ratios compare runs under the same machine load.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, git_sha  # noqa: E402

from funart.batch import BatchConfig, run_batch  # noqa: E402
from funart.fsio import atomic_write_text  # noqa: E402


def noop(item: dict) -> dict:
    """The no-op task of the overhead measurement (top level, so workers can import it)."""
    return {"i": item["i"]}


def _items(root: Path, n: int, frames: int, size: tuple[int, int]) -> list[dict]:
    cap = {"frames": frames, "width": size[0], "height": size[1]}
    return [{"seed": 100 + i, "out": str(root / f"scene_{i:02d}"), "objects": 2, "capture": cap} for i in range(n)]


def _batch(backend: str, items: list[dict], workers: int) -> tuple[float, int]:
    t0 = time.perf_counter()
    results = run_batch("generate", items, BatchConfig(backend=backend, workers=workers))
    return time.perf_counter() - t0, sum(r.status == "ok" for r in results)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--items", type=int, default=8, help="generate items per backend (default 8)")
    parser.add_argument("--noop", type=int, default=200, help="no-op items for the per-task overhead (default 200)")
    parser.add_argument("--workers", type=int, default=2, help="pool workers / local Ray CPUs (default 2: this machine's cores)")
    parser.add_argument("--frames", type=int, default=20, help="capture frames per item (default 20)")
    parser.add_argument("--size", default="96x72", help="capture width x height (default 96x72)")
    parser.add_argument("--smoke", action="store_true", help="2 items of 3 frames, 20 no-op items")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_batch.json")
    parser.add_argument("--scratch", type=Path, default=None, help="where the items are written (default: a temp folder)")
    args = parser.parse_args(argv)
    if args.smoke:
        args.items, args.noop, args.frames = 2, 20, 3
    import ray

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    scratch = Path(tempfile.mkdtemp(prefix="bench_batch.", dir=args.scratch))
    # the benchmark's own folder on the workers' path, so they can import noop
    os.environ["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parent), *filter(None, [os.environ.get("PYTHONPATH")])])
    size = tuple(int(v) for v in args.size.lower().split("x"))
    records: dict[str, dict] = {}
    try:
        for backend in ("serial", "process"):
            secs, ok = _batch(backend, _items(scratch / backend, args.items, args.frames, size), args.workers)
            records[backend] = {"seconds": secs, "ok": ok, "items_per_s": args.items / secs}
        t0 = time.perf_counter()
        ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
        ray_init_s = time.perf_counter() - t0
        secs, ok = _batch("ray", _items(scratch / "ray", args.items, args.frames, size), args.workers)
        records["ray"] = {"seconds": secs + ray_init_s, "seconds_after_init": secs, "ray_init_s": ray_init_s, "ok": ok,
                          "items_per_s": args.items / (secs + ray_init_s)}
        overhead, first = {}, {}
        for backend in ("ray", "process"):
            stamps: list[float] = []
            t0 = time.perf_counter()
            res = run_batch(noop, [{"i": i} for i in range(args.noop)], BatchConfig(backend=backend, workers=args.workers),
                            on_result=lambda r: stamps.append(time.perf_counter()))
            assert all(r.status == "ok" for r in res)
            first[backend] = stamps[0] - t0  # start-up: the pool's spawn, or Ray's worker lease
            overhead[backend] = (stamps[-1] - stamps[0]) / (len(stamps) - 1)  # steady state: batch wall time per extra item
        ray.shutdown()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    load = os.getloadavg()[0]
    summary = {
        "items": args.items, "frames": args.frames, "size": list(size), "workers": args.workers, "noop_items": args.noop,
        "backends": records, "per_task_overhead_s": overhead, "first_result_s": first,
        "ratios": {
            "process_vs_serial_throughput": records["process"]["items_per_s"] / records["serial"]["items_per_s"],
            "ray_vs_serial_throughput": records["ray"]["items_per_s"] / records["serial"]["items_per_s"],
            "ray_vs_process_throughput": records["ray"]["items_per_s"] / records["process"]["items_per_s"],
            "ray_after_init_vs_process_throughput": records["process"]["seconds"] / records["ray"]["seconds_after_init"],
            "ray_vs_process_per_task_overhead": overhead["ray"] / overhead["process"],
        },
        "load_1min": load, "cpus": os.cpu_count(), "git_sha": git_sha(),
    }
    atomic_write_text(args.out, json.dumps(summary, indent=1) + "\n")
    print(f"{'backend':<8} {'seconds':>8} {'items/s':>8} {'x serial':>9}")
    for name, r in records.items():
        print(f"{name:<8} {r['seconds']:>8.2f} {r['items_per_s']:>8.3f} {r['items_per_s'] / records['serial']['items_per_s']:>9.2f}")
    print(f"ray.init {ray_init_s:.2f} s (included in ray's seconds); ray after init {records['ray']['seconds_after_init']:.2f} s")
    print(f"per-task overhead (no-op, steady state): ray {overhead['ray'] * 1e3:.1f} ms, process {overhead['process'] * 1e3:.1f} ms, "
          f"ratio {summary['ratios']['ray_vs_process_per_task_overhead']:.2f}; first result after: ray {first['ray']:.2f} s "
          f"(instance already up), process {first['process']:.2f} s (spawning the pool)")
    print(f"load {load:.1f} on {os.cpu_count()} CPUs; wrote {args.out} (git {summary['git_sha']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
