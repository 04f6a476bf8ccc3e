"""``funart batch``: run / capture / generate over many inputs (process pool, or Ray)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
from pathlib import Path

from funart.cli import command, existing_path, positive_float, positive_int
from funart.commands.run import _add_run_options, _config
from funart.errors import InputError
from funart.outputs import add_output, check_output_dir

_UNITS = {"": 1, "b": 1, "k": 1 << 10, "kb": 10**3, "kib": 1 << 10, "m": 1 << 20, "mb": 10**6, "mib": 1 << 20,
          "g": 1 << 30, "gb": 10**9, "gib": 1 << 30, "t": 1 << 40, "tb": 10**12, "tib": 1 << 40}


def memory_size(text: str) -> int:
    """argparse type: bytes, e.g. ``4GiB``, ``512M``, ``2e9``."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:e[0-9]+)?)\s*([a-z]*)\s*", text.lower())
    if not m or m.group(2) not in _UNITS or float(m.group(1)) * _UNITS[m.group(2)] < 1:
        raise argparse.ArgumentTypeError(f"expected a memory size such as 4GiB, 512MiB or a byte count, got {text!r}")
    return int(float(m.group(1)) * _UNITS[m.group(2)])


def _configure(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="task", metavar="TASK", required=True)
    common = argparse.ArgumentParser(add_help=False)
    add_output(common, "--out", required=True, help="output root: one folder per item (see --overwrite)")
    common.add_argument("--backend", choices=["process", "ray", "serial"], default="process", help="local process pool (default), Ray, or serial (in this process, for debugging)")
    common.add_argument("--workers", type=positive_int, default=2, help="process pool size, or the CPUs of the local Ray instance (default 2)")
    common.add_argument("--timeout", type=positive_float, default=None, metavar="SECONDS", help="per-item limit: an item running longer is stopped and reported failed")
    common.add_argument("--resume", action="store_true", help="skip items whose output manifest says they are done with the same settings and unchanged inputs")
    common.add_argument("--ray-address", default=None, help="connect to an existing Ray cluster (e.g. auto, ray://head:10001); default: RAY_ADDRESS, else a local instance")
    common.add_argument("--cpus-per-item", type=positive_float, default=1.0, help="CPUs each item asks Ray for (process pool: its threads); default 1")
    common.add_argument("--memory-per-item", type=memory_size, default=None, help="memory each item asks Ray for, e.g. 4GiB (process pool: caps workers at RAM / this)")
    r = sub.add_parser("run", parents=[common], help="funart run on every sequence folder (holding sequence.json) under ROOT")
    r.add_argument("root", type=existing_path, help="folder searched for sequence folders; OUT mirrors its layout")
    _add_run_options(r)  # the same options as funart run, --quiet included
    r.set_defaults(device="cpu")  # workers share the machine (--device auto or cuda to use a GPU)
    c = sub.add_parser("capture", parents=[common], help="virtual capture of every scene folder (holding scene_graph.json) under ROOT")
    c.add_argument("root", type=existing_path, help="folder searched for scene folders; OUT mirrors its layout")
    c.add_argument("--frames", type=positive_int, default=60)
    c.add_argument("--width", type=positive_int, default=320)
    c.add_argument("--height", type=positive_int, default=240)
    g = sub.add_parser("generate", parents=[common], help="N procedural scenes (ground truth + virtual capture) for datasets")
    g.add_argument("--scenes", type=positive_int, required=True)
    g.add_argument("--seed", type=int, default=0, help="seed of the first scene; scene i uses seed + i")
    g.add_argument("--objects", type=positive_int, default=None)
    g.add_argument("--frames", type=int, default=0, help="also capture each scene with this many frames (0: no capture)")
    g.add_argument("--width", type=positive_int, default=320)
    g.add_argument("--height", type=positive_int, default=240)
    for q in (c, g):
        q.add_argument("--quiet", action="store_true", help="no progress bar")


def _items(args: argparse.Namespace) -> list[dict]:
    out = args.out
    if args.task == "run":
        seqs = sorted(p.parent for p in Path(args.root).rglob("sequence.json"))
        cfg = {k: v for k, v in dataclasses.asdict(_config(args)).items() if k != "progress"}
        return [{"sequence": str(s), "out": str(out / s.relative_to(args.root)), "config": cfg} for s in seqs]
    if args.task == "capture":
        scenes = sorted(p.parent for p in Path(args.root).rglob("scene_graph.json"))
        cfg = {"frames": args.frames, "width": args.width, "height": args.height}
        return [{"scene": str(s), "out": str(out / s.relative_to(args.root)), "config": cfg} for s in scenes]
    cap = {"frames": args.frames, "width": args.width, "height": args.height} if args.frames > 0 else None
    return [{"seed": args.seed + i, "out": str(out / f"scene_{args.seed + i:05d}"), "objects": args.objects, "capture": cap} for i in range(args.scenes)]


@command("batch", "Run a task (run, capture, generate) over many inputs on a process pool or Ray", _configure)
def run(args: argparse.Namespace) -> int:
    from funart.batch import TASKS, BatchConfig, run_batch, summary
    from funart.fsio import atomic_write_text
    from funart.manifest import current_spec, manifest_for, write_manifest
    from funart.progress import progress_bar

    config = BatchConfig(
        backend=args.backend, workers=args.workers, timeout_s=args.timeout, resume=args.resume, cpus_per_item=args.cpus_per_item,
        memory_per_item=args.memory_per_item, ray_address=args.ray_address,
    )
    items = _items(args)
    if not items:
        raise InputError(f"funart batch {args.task}: no inputs found under {getattr(args, 'root', args.out)}")
    task = TASKS[args.task]
    for item in items:  # every item's folder, before any item runs
        check_output_dir(item["out"], task.name, [item[k] for k in task.input_keys], args.overwrite, f"--out item {item['out']}")
    results, counts = [], {"ok": 0, "failed": 0, "skipped": 0}

    def record(r, advance) -> None:
        results.append(r)
        counts[r.status] += 1
        advance(f"{counts['ok']} ok, {counts['failed']} failed" + (f", {counts['skipped']} skipped" if counts["skipped"] else ""))

    args.out.mkdir(parents=True, exist_ok=True)
    # marked unfinished until the end, so a killed batch leaves a root that is still a FunArt output
    write_manifest(args.out, manifest_for(current_spec(), "failed", "not finished: the batch was stopped before its end"))
    interrupted = False
    try:
        with progress_bar(len(items), f"batch {args.task}", enabled=not args.quiet) as advance:
            run_batch(args.task, items, config, on_result=lambda r: record(r, advance))
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:  # the report and the root's manifest also after Ctrl-C: what finished is recorded
        report = summary(sorted(results, key=lambda r: r.index))
        report["not_run"] = len(items) - len(results)
        atomic_write_text(args.out / "batch_report.json", json.dumps(report, indent=1, default=str))
        status = "ok" if report["failed"] == 0 and not interrupted and report["not_run"] == 0 else "failed"
        error = "interrupted" if interrupted else (f"{report['failed']} of {len(items)} items failed" if report["failed"] else None)
        write_manifest(args.out, manifest_for(current_spec(), status, error))
    for r in report["results"]:
        if r["status"] == "failed":
            print(f"item {r['index']} ({r['item'].get('out')}) failed: {(r['error'] or '').splitlines()[0]}")
    skipped = f", {report['skipped']} already done (--resume)" if report["skipped"] else ""
    print(f"{report['items']} items: {report['ok']} ok{skipped}, {report['failed']} failed; report: {args.out / 'batch_report.json'}")
    return 0 if report["failed"] == 0 else 2
