"""Benchmark of virtual capture + instance TSDF mapping on a small procedural-library room.

    .venv/bin/python benchmarks/bench_mapping.py --smoke                  # 64 x 48, 8 frames, 2 cm
    .venv/bin/python benchmarks/bench_mapping.py                          # 640 x 480, 60 frames, 1 cm
    .venv/bin/python benchmarks/bench_mapping.py --width 320 --height 240 --frames 40

Measures, per frame: capture (ray cast + noise + shading), integration (TSDF + label voting);
once: geometric segmentation, instance annotation, extraction; the map's size (blocks, observed
voxels, MB of voxel storage, MB on disk), the peak traced Python/numpy memory of integration
(tracemalloc) and the process's peak RSS; and the accuracy: median / p90 distance of the map's
zero crossings (all, and per instance) to the ground-truth meshes, the IoU of GT objects with their
instances (GT masks and geometric segmenter). Prints a table and writes one JSON record per case
(name, params, device, median, p90, n, git sha) to --out (default benchmarks/results/bench_mapping.json).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from _common import git_sha  # noqa: E402



def record(name: str, params: dict, values: list[float], sha: str, unit: str = "s") -> dict:
    v = np.asarray(values, dtype=np.float64)
    return {
        "name": name,
        "params": params,
        "device": f"cpu ({platform.processor() or platform.machine()})",
        "unit": unit,
        "median": float(np.median(v)),
        "p90": float(np.percentile(v, 90)),
        "n": int(len(v)),
        "git_sha": sha,
    }


def make_scene(kind: str):
    from funart.capture.demo import box_room_scene, library_room_scene

    if kind == "library":
        try:
            return library_room_scene(0)
        except ImportError:  # procgen not available: fall back to the box room
            pass
    return box_room_scene(4)


def run(args) -> list[dict]:
    from funart.capture import CaptureConfig, DepthNoiseConfig, capture_sequence
    from funart.datasets.rgbd import RGBDSequence
    from funart.mapping import GeometricSegmenter, InstanceTSDF, MaskSegmenter, TSDFConfig, annotate_instances, extract_objects, save_map
    from funart.mapping.evaluate import closest_gt, instance_overlap

    sha = git_sha()
    scene = make_scene(args.scene)
    noise = DepthNoiseConfig()
    if args.pose_jitter_m is not None or args.pose_jitter_deg is not None:
        noise = dataclasses.replace(
            noise,
            pose_jitter_trans_m=noise.pose_jitter_trans_m if args.pose_jitter_m is None else args.pose_jitter_m,
            pose_jitter_rot_deg=noise.pose_jitter_rot_deg if args.pose_jitter_deg is None else args.pose_jitter_deg,
        )
    params = {
        "scene": scene.name,
        "objects": len(scene.objects),
        "width": args.width,
        "height": args.height,
        "frames": args.frames,
        "voxel_size_m": args.voxel,
        "seed": args.seed,
        "pose_jitter_m": noise.pose_jitter_trans_m,
        "pose_jitter_deg": noise.pose_jitter_rot_deg,
    }
    cfg = CaptureConfig(frames=args.frames, width=args.width, height=args.height, seed=args.seed, noise=noise)
    seq = capture_sequence(scene, cfg)
    frames, t_cap = [], []
    seq.frame(0)  # warm-up: builds the ray-casting scene
    for i in range(len(seq)):
        t0 = time.perf_counter()
        frames.append(seq.frame(i))
        t_cap.append(time.perf_counter() - t0)
    mem = RGBDSequence.from_frames(seq.intrinsics, frames, seq.instance_names, seq.source)
    out = [record("capture_frame", params, t_cap, sha)]

    tcfg = TSDFConfig(voxel_size_m=args.voxel)
    tsdf = InstanceTSDF(tcfg)
    t_int = []
    tracemalloc.start()
    for f in frames:
        t0 = time.perf_counter()
        tsdf.integrate(f.depth_m, f.T_world_cam, mem.intrinsics, f.instance)
        t_int.append(time.perf_counter() - t0)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out.append(record("integrate_frame", params, t_int, sha))
    t0 = time.perf_counter()
    annotate_instances(tsdf, mem)
    out.append(record("annotate_instances", params, [time.perf_counter() - t0], sha))
    t0 = time.perf_counter()
    objs = extract_objects(tsdf)
    out.append(record("extract_objects", params, [time.perf_counter() - t0], sha))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        save_map(tsdf, Path(tmp) / "map")
        t_save = time.perf_counter() - t0
        disk = sum(p.stat().st_size for p in (Path(tmp) / "map").iterdir())
    out.append(record("save_map", params, [t_save], sha))
    out.append(record("map_blocks", params, [tsdf.n_blocks], sha, unit="count"))
    out.append(record("map_observed_voxels", params, [tsdf.n_voxels_observed], sha, unit="count"))
    out.append(record("map_storage_mb", params, [tsdf.nbytes / 1e6], sha, unit="MB"))
    out.append(record("map_disk_mb", params, [disk / 1e6], sha, unit="MB"))
    out.append(record("integrate_peak_traced_mb", params, [peak / 1e6], sha, unit="MB"))

    cr = tsdf.crossings()
    d_all, _ = closest_gt(scene, cr.points)
    out.append(record("surface_dist_all_mm", params, list(d_all * 1000), sha, unit="mm"))
    d_obj = []
    for o in objs:
        d, _ = closest_gt(scene, o.points_world)
        d_obj.append(d)
    if d_obj:
        out.append(record("surface_dist_objects_mm", params, list(np.concatenate(d_obj) * 1000), sha, unit="mm"))
    ious = [m.iou for m in instance_overlap(tsdf, scene)]
    out.append(record("iou_gt_masks", params, ious, sha, unit="iou"))

    # the class-agnostic path on the same frames
    seg = GeometricSegmenter()
    t0 = time.perf_counter()
    seg.segment_map(tsdf)
    out.append(record("geometric_segment", params, [time.perf_counter() - t0], sha))
    ious_g = [m.iou for m in instance_overlap(tsdf, scene)]
    out.append(record("iou_geometric", params, ious_g, sha, unit="iou"))
    out.append(record("geometric_instances", params, [len(tsdf.instance_ids())], sha, unit="count"))
    out.append(record("peak_rss_mb", params, [resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024], sha, unit="MB"))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--smoke", action="store_true", help="tiny run: 64 x 48, 8 frames, 2 cm voxels")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--voxel", type=float, default=0.01, help="TSDF voxel size, m")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scene", choices=("library", "boxes"), default="library")
    p.add_argument("--pose-jitter-m", type=float, default=None, help="override the capture's pose jitter (m, per axis)")
    p.add_argument("--pose-jitter-deg", type=float, default=None, help="override the capture's rotation jitter (deg, per axis)")
    p.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_mapping.json")
    args = p.parse_args(argv)
    if args.smoke:
        args.width, args.height, args.frames, args.voxel = 64, 48, 8, 0.02
    records = run(args)
    print(f"{'case':28s} {'unit':6s} {'median':>12s} {'p90':>12s} {'n':>8s}")
    for r in records:
        print(f"{r['name']:28s} {r['unit']:6s} {r['median']:12.5g} {r['p90']:12.5g} {r['n']:8d}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("".join(json.dumps(r) + "\n" for r in records))
    print(f"wrote {len(records)} records to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
