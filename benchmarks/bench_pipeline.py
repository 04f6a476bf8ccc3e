"""Per-stage time and peak memory of ``funart run`` on the demo scene, per object, on CPU.

    .venv/bin/python benchmarks/bench_pipeline.py                 # shipped weights, demo scene
    .venv/bin/python benchmarks/bench_pipeline.py --smoke         # 1 object, 10 frames, R=32
    .venv/bin/python benchmarks/bench_pipeline.py --tiny-random   # plumbing only: random tiny nets

Each stage runs in the same process as the others (peak RSS is the process high-water mark when
the stage ends). The table puts the per-object conversion (objects stage) and head (predict
stage) times next to the seed's figures on its GPU: 400 ms TSDF -> O-Voxel and 10 ms decoder.
Writes one JSON record per stage to --out (default benchmarks/results/bench_pipeline.json).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from _common import git_sha  # noqa: E402
SEED_PER_OBJECT_S = {"objects": 0.400, "predict": 0.010}



def tiny_random_weights(folder: Path) -> tuple[str, str]:
    """A random tiny SC-VAE pair and tiny predictor (timings of the plumbing, not of the models)."""
    import torch

    sys.path.insert(0, str(REPO / "tests"))
    from test_run_pipeline import _write_tiny_backbone

    from funart.model.checkpoint import save_weights
    from funart.model.config import get_preset
    from funart.model.predictor import FunArtPredictor

    torch.manual_seed(0)
    _write_tiny_backbone(folder / "bb")
    return str(folder / "bb"), str(save_weights(FunArtPredictor(get_preset("tiny")), folder / "tiny.safetensors"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--tiny-random", action="store_true", help="random tiny backbone + predictor instead of the shipped weights")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--objects", type=int, default=3)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_pipeline.json")
    args = ap.parse_args()
    if args.smoke:
        args.objects, args.frames, args.tiny_random, args.resolution = 1, 10, True, 32

    from funart.capture import CaptureConfig, capture_to_disk
    from funart.pipeline import RunConfig, run_pipeline
    from funart.procgen import generate_scene

    work = Path(tempfile.mkdtemp(prefix="bench_pipeline_"))
    backbone, weights, preset = "native", None, None
    if args.tiny_random:
        backbone, weights = tiny_random_weights(work)
        preset = "tiny"
        args.resolution = 32
    scene = generate_scene(args.seed, n_objects=args.objects)
    capture_to_disk(scene, work / "seq", CaptureConfig(frames=args.frames, width=320, height=240, seed=args.seed))
    cfg = RunConfig(device="cpu", backbone=backbone, weights=weights, preset=preset, resolution=args.resolution,
                    min_frames_seen=1, min_score=0.0 if args.tiny_random else 0.25, progress=False, cache_dir=str(work / "cache"))
    result = run_pipeline(work / "seq", work / "out", cfg)
    n_obj = max(1, result.report.get("num_objects", 0))
    sha = git_sha()
    records = []
    print(f"funart run on the demo scene (seed {args.seed}, {len(scene.objects)} objects placed, {n_obj} reconstructed, "
          f"{args.frames} frames, R={args.resolution}, {'tiny random' if args.tiny_random else 'shipped'} weights): status {result.status}")
    print(f"{'stage':10s} {'status':8s} {'total s':>9s} {'per obj s':>10s} {'peak RSS MB':>12s} {'seed GPU / obj':>15s}")
    for st in result.stages:
        per = st.seconds / n_obj
        ref = SEED_PER_OBJECT_S.get(st.name)
        print(f"{st.name:10s} {st.status:8s} {st.seconds:9.2f} {per:10.3f} {st.peak_rss_mb:12.0f} {('%.3f' % ref) if ref else '-':>15s}")
        records.append({"name": f"stage/{st.name}", "params": {"seed": args.seed, "objects": n_obj, "frames": args.frames, "resolution": args.resolution,
                        "tiny_random": args.tiny_random}, "device": "cpu", "median_s": st.seconds, "p90_s": st.seconds, "per_object_s": per,
                        "peak_rss_mb": st.peak_rss_mb, "status": st.status, "seed_gpu_per_object_s": ref, "git_sha": sha,
                        "machine": f"{platform.machine()} {platform.processor() or ''}".strip()})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(json.dumps(r) for r in records) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
