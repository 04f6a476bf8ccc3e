"""Benchmark: direct TSDF -> O-Voxel vs the mesh route (marching cubes on the same TSDF + the
TRELLIS.2 QEF mesh converter), time per object and dual-vertex error to the TRUE surface.

    .venv/bin/python benchmarks/bench_ovoxel.py --smoke            # R = 64, one repeat, tiny recon scene
    .venv/bin/python benchmarks/bench_ovoxel.py                    # R = 128, 256, 512, 3 repeats
    .venv/bin/python benchmarks/bench_ovoxel.py --resolutions 128,256 --repeats 5 --no-recon

Cases:
- analytic: a sphere (r = 0.25 m) and a rotated box (0.5 x 0.4 x 0.3 m) voxelised into a dense 1 cm TSDF
  (truncation 4 cm) sampled trilinearly (``funart.ovoxel.analytic.GridTSDF``); instance points are
  dense samples of the true surface. Error = |exact SDF| at each dual vertex.
- recon (unless --no-recon): a virtual capture of a small room mapped into funart.mapping's
  InstanceTSDF; the cabinet instance. The mesh route runs marching cubes on the map's voxels
  (observed only) over the instance's bbox and keeps the faces within one TSDF voxel of the
  instance's points (the crop the direct route gets from its candidate cells). Error = distance
  to the nearest GT surface (objects and room).

Both routes use the same canonical frame (so the same O-Voxel grid). The mesh route's time is
marching cubes + conversion (both also reported). Marching cubes: scikit-image. Prints a table
and writes one JSON record per case (name, params, device, median, p90, n, git sha, errors) to
--out (default benchmarks/results/bench_ovoxel.json).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from _common import git_sha  # noqa: E402

from funart.fsio import atomic_write_text  # noqa: E402
from funart.geometry import Canonicalization  # noqa: E402
from funart.ovoxel import MeshToOVoxelConfig, TSDFToOVoxelConfig, mesh_to_ovoxel, tsdf_to_ovoxel  # noqa: E402
from funart.ovoxel.analytic import BoxSDF, GridTSDF, SphereSDF  # noqa: E402



def marching_cubes(values: np.ndarray, mask: np.ndarray, origin: np.ndarray, voxel_m: float):
    """Zero level set of a (X, Y, Z) grid whose voxel (i, j, k) centre is origin + ijk * voxel_m."""
    import trimesh
    from skimage.measure import marching_cubes as mc

    verts, faces, _, _ = mc(values, level=0.0, spacing=(voxel_m,) * 3, mask=mask, gradient_direction="ascent")
    return trimesh.Trimesh(verts + origin, faces, process=False)


class Case:
    """One object: a TSDF sampler, instance points, a dense grid for marching cubes, an error function."""

    def __init__(self, name, tsdf, points, canonical, grid_values, grid_mask, grid_origin, voxel_m, error_fn):
        self.name, self.tsdf, self.points, self.canonical = name, tsdf, points, canonical
        self.grid_values, self.grid_mask, self.grid_origin, self.voxel_m = grid_values, grid_mask, grid_origin, voxel_m
        self.error_fn = error_fn
        from scipy.spatial import cKDTree

        self.point_tree = cKDTree(points)


def analytic_case(kind: str, n_points: int, rng: np.random.Generator, voxel_m: float = 0.01) -> Case:
    if kind == "sphere":
        sdf = SphereSDF(radius_m=0.25)
        lo, hi = np.full(3, -0.25), np.full(3, 0.25)
    else:  # a box turned off the TSDF grid, so trilinear interpolation is not exact on its faces
        from funart.geometry import rotation_about_axis

        rot = rotation_about_axis([1.0, 2.0, 3.0], 0.6)
        sdf = BoxSDF(half_extents_m=(0.25, 0.2, 0.15), rotation=tuple(map(tuple, rot)))
        corners = sdf.corners()
        lo, hi = corners.min(0), corners.max(0)
    grid = GridTSDF.from_sdf(sdf, lo - 0.1, hi + 0.1, voxel_m, truncation_m=4 * voxel_m)
    canon = Canonicalization.from_points(np.stack([lo, hi]), margin=0.99999)
    origin = grid.origin + 0.5 * voxel_m
    return Case(kind, grid, sdf.surface_points(n_points, rng), canon, grid.values, grid.weights > 0, origin, voxel_m, sdf.distance)


def recon_case(smoke: bool) -> Case:
    from funart.capture import CaptureConfig, capture_sequence
    from funart.capture.demo import box_room_scene
    from funart.datasets.rgbd import RGBDSequence
    from funart.mapping import MaskSegmenter, TSDFConfig, build_map, extract_objects
    from funart.mapping.evaluate import closest_gt

    voxel = 0.02 if smoke else 0.01
    cfg = CaptureConfig(frames=12, width=96, height=72, seed=0) if smoke else CaptureConfig(frames=40, width=240, height=180, seed=0)
    scene = box_room_scene(2)
    seq = capture_sequence(scene, cfg)
    mem = RGBDSequence.from_frames(seq.intrinsics, list(seq), seq.instance_names, seq.source)
    tsdf, _ = build_map(mem, MaskSegmenter(), TSDFConfig(voxel_size_m=voxel))
    obj = next(o for o in extract_objects(tsdf) if o.gt_name == "cabinet_0")
    # dense voxel grid over the instance's bbox (+2 voxels) for marching cubes; centres at k * voxel
    lo = np.floor(obj.bbox_world[0] / voxel) - 2
    hi = np.ceil(obj.bbox_world[1] / voxel) + 2
    axes = [np.arange(lo[i], hi[i] + 1) * voxel for i in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    d, obs = tsdf.sample(np.stack([X, Y, Z], axis=-1).reshape(-1, 3))
    shape = X.shape
    return Case(
        f"recon_cabinet_{int(voxel * 1000)}mm",
        tsdf,
        obj.points_world,
        obj.canonicalization,
        d.reshape(shape),
        obs.reshape(shape),
        lo * voxel,
        voxel,
        lambda p: closest_gt(scene, p)[0],
    )


def timed(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, times


def run_case(case: Case, R: int, repeats: int, sha: str) -> list[dict]:
    device = f"cpu ({platform.processor() or platform.machine()})"
    records = []

    def direct():
        return tsdf_to_ovoxel(case.tsdf, case.points, case.canonical, TSDFToOVoxelConfig(resolution=R))

    def mesh_route():
        t0 = time.perf_counter()
        mesh = marching_cubes(case.grid_values, case.grid_mask, case.grid_origin, case.voxel_m)
        # the instance's part of the level set: faces within one TSDF voxel of its points
        dist, _ = case.point_tree.query(mesh.triangles_center, distance_upper_bound=case.voxel_m)
        mesh.update_faces(np.isfinite(dist))
        mesh.remove_unreferenced_vertices()
        t1 = time.perf_counter()
        ov = mesh_to_ovoxel(mesh, case.canonical, MeshToOVoxelConfig(resolution=R))
        return ov, (t1 - t0, time.perf_counter() - t1, len(mesh.faces))

    for route, fn in (("direct", direct), ("mesh", mesh_route)):
        out, times = timed(fn, repeats)
        ov, extra = (out, None) if route == "direct" else out
        err = case.error_fn(ov.positions_metric())
        rec = {
            "name": f"ovoxel/{case.name}/{route}/R{R}",
            "params": {"case": case.name, "route": route, "resolution": R, "tsdf_voxel_m": case.voxel_m, "repeats": repeats},
            "device": device,
            "unit": "s",
            "median": float(np.median(times)),
            "p90": float(np.percentile(times, 90)),
            "n": len(times),
            "git_sha": sha,
            "active_voxels": len(ov),
            "ovoxel_cell_m": ov.voxel_size_m,
            "err_median_m": float(np.median(err)),
            "err_p90_m": float(np.percentile(err, 90)),
        }
        if extra is not None:
            rec.update({"marching_cubes_s": extra[0], "convert_s": extra[1], "mc_faces": extra[2]})
        records.append(rec)
    return records


def print_table(records: list[dict]) -> None:
    head = f"{'case':22s} {'R':>4s} {'route':7s} {'time med s':>10s} {'p90 s':>7s} {'voxels':>8s} {'err med mm':>10s} {'err p90 mm':>10s} {'med/TSDF vox':>12s}"
    print(head)
    print("-" * len(head))
    for r in records:
        p = r["params"]
        print(
            f"{p['case']:22s} {p['resolution']:4d} {p['route']:7s} {r['median']:10.3f} {r['p90']:7.3f} {r['active_voxels']:8d} "
            f"{1000 * r['err_median_m']:10.3f} {1000 * r['err_p90_m']:10.3f} {r['err_median_m'] / p['tsdf_voxel_m']:12.3f}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--smoke", action="store_true", help="tiny run: R = 64, one repeat, small recon scene")
    parser.add_argument("--resolutions", default="128,256,512", help="comma-separated O-Voxel resolutions")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per case (after none: the first run is timed too)")
    parser.add_argument("--no-recon", action="store_true", help="skip the reconstructed-object case")
    parser.add_argument("--points", type=int, default=200_000, help="instance surface points of the analytic cases")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_ovoxel.json")
    args = parser.parse_args(argv)
    resolutions = [64] if args.smoke else [int(r) for r in args.resolutions.split(",")]
    repeats = 1 if args.smoke else args.repeats
    n_points = 20_000 if args.smoke else args.points
    rng = np.random.default_rng(0)
    sha = git_sha()

    cases = [analytic_case("sphere", n_points, rng), analytic_case("box", n_points, rng)]
    if not args.no_recon:
        cases.append(recon_case(args.smoke))
    records = []
    for case in cases:
        for R in resolutions:
            recs = run_case(case, R, repeats, sha)
            records.extend(recs)
            print_table(recs)
            sys.stdout.flush()
    print()
    print_table(records)
    atomic_write_text(args.out, "\n".join(json.dumps(r) for r in records) + "\n")
    print(f"wrote {len(records)} records to {args.out} (git {sha})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
