"""``funart batch``: run / capture / generate over many inputs (process pool, or Ray)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from funart.cli import command, existing_path
from funart.errors import InputError


def _configure(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="task", metavar="TASK", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--out", type=Path, required=True, help="output root: one folder per item")
    common.add_argument("--workers", type=int, default=2, help="parallel workers (default 2)")
    common.add_argument("--backend", choices=["process", "ray", "serial"], default="process", help="local process pool (default), Ray, or serial")
    r = sub.add_parser("run", parents=[common], help="funart run on every sequence folder (holding sequence.json) under ROOT")
    r.add_argument("root", type=existing_path)
    r.add_argument("--weights", default=None)
    r.add_argument("--backbone", default="native")
    r.add_argument("--resolution", type=int, default=64)
    r.add_argument("--device", default="cpu", help="workers share the machine: cpu by default")
    r.add_argument("--no-sim", action="store_true")
    c = sub.add_parser("capture", parents=[common], help="virtual capture of every scene folder (holding scene_graph.json) under ROOT")
    c.add_argument("root", type=existing_path)
    c.add_argument("--frames", type=int, default=60)
    c.add_argument("--width", type=int, default=320)
    c.add_argument("--height", type=int, default=240)
    g = sub.add_parser("generate", parents=[common], help="N procedural scenes (ground truth + virtual capture) for datasets")
    g.add_argument("--scenes", type=int, required=True)
    g.add_argument("--seed", type=int, default=0, help="seed of the first scene; scene i uses seed + i")
    g.add_argument("--objects", type=int, default=None)
    g.add_argument("--frames", type=int, default=0, help="also capture each scene with this many frames (0: no capture)")
    g.add_argument("--width", type=int, default=320)
    g.add_argument("--height", type=int, default=240)


def _items(args: argparse.Namespace) -> list[dict]:
    out = args.out
    if args.task == "run":
        seqs = sorted(p.parent for p in Path(args.root).rglob("sequence.json"))
        cfg = {"weights": args.weights, "backbone": args.backbone, "resolution": args.resolution, "device": args.device, "sim": not args.no_sim}
        return [{"sequence": str(s), "out": str(out / s.relative_to(args.root)), "config": cfg} for s in seqs]
    if args.task == "capture":
        scenes = sorted(p.parent for p in Path(args.root).rglob("scene_graph.json"))
        cfg = {"frames": args.frames, "width": args.width, "height": args.height}
        return [{"scene": str(s), "out": str(out / s.relative_to(args.root)), "config": cfg} for s in scenes]
    cap = {"frames": args.frames, "width": args.width, "height": args.height} if args.frames > 0 else None
    return [{"seed": args.seed + i, "out": str(out / f"scene_{args.seed + i:05d}"), "objects": args.objects, "capture": cap} for i in range(args.scenes)]


@command("batch", "Run a task (run, capture, generate) over many inputs on a process pool or Ray", _configure)
def run(args: argparse.Namespace) -> int:
    from funart.batch import run_batch, summary
    from funart.fsio import atomic_write_text
    from funart.progress import progress_bar

    items = _items(args)
    if not items:
        raise InputError(f"funart batch {args.task}: no inputs found under {getattr(args, 'root', args.out)}")
    with progress_bar(len(items), f"batch {args.task}") as advance:
        results = run_batch(args.task, items, workers=args.workers, backend=args.backend, on_result=lambda r: advance(f"{r.index}: {r.status}"))
    report = summary(results)
    atomic_write_text(args.out / "batch_report.json", json.dumps(report, indent=1, default=str))
    for r in results:
        if r.status != "ok":
            print(f"item {r.index} failed: {(r.error or '').splitlines()[0]}")
    print(f"{report['ok']}/{report['items']} ok; report: {args.out / 'batch_report.json'}")
    return 0 if report["failed"] == 0 else 2
