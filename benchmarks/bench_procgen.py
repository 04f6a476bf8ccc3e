"""Benchmark of funart.procgen: object generation per category and scene composition, on CPU.

    .venv/bin/python benchmarks/bench_procgen.py --smoke          # 2 seeds per category, 1 scene
    .venv/bin/python benchmarks/bench_procgen.py --seeds 10 --scenes 5

Cases:
- object/<category>: one ``generate_object`` call (CSG with manifold3d, mesh conversion and
  validation, FIE extraction); objects/s = 1 / median. Extras: mean parts, FIEs and triangles.
- object/all: every category once per seed; objects/s = objects / total time.
- scene/n<N>: one ``generate_scene`` with N objects (generation, placement and the FCL
  free-range sweeps of every limited joint). Extras: mean placed objects, swept parts and
  truncated ranges per scene.

Prints a table and writes one JSON record per case (name, params, device, median_s, p90_s, n,
git sha, extras) to --out (default benchmarks/results/bench_procgen.json).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from _common import git_sha  # noqa: E402



def record(name: str, params: dict, seconds: list[float], sha: str, **extra) -> dict:
    s = np.asarray(seconds)
    return {"name": name, "params": params, "device": "cpu", "median_s": float(np.median(s)),
            "p90_s": float(np.percentile(s, 90)), "n": int(len(s)), "git_sha": sha, **extra}


def object_cases(seeds: list[int], sha: str) -> list[dict]:
    from funart.procgen import CATEGORIES, generate_object

    generate_object("base_cabinet", 0)  # warm-up (imports, manifold3d init)
    out, total_t, total_n = [], 0.0, 0
    for cat in CATEGORIES:
        times, parts, fies, tris = [], [], [], []
        for s in seeds:
            t0 = time.perf_counter()
            obj = generate_object(cat, s)
            times.append(time.perf_counter() - t0)
            parts.append(len(obj.parts))
            fies.append(len(obj.all_fies))
            tris.append(len(obj.base_mesh.faces) + sum(len(p.mesh.faces) for p in obj.parts))
        total_t += sum(times)
        total_n += len(times)
        out.append(record(f"object/{cat}", {"seeds": len(seeds)}, times, sha, objects_per_s=1.0 / float(np.median(times)),
                          mean_parts=float(np.mean(parts)), mean_fies=float(np.mean(fies)), mean_triangles=float(np.mean(tris))))
    per_obj = [r["median_s"] for r in out]
    out.append(record("object/all", {"seeds": len(seeds), "categories": len(CATEGORIES)}, per_obj, sha,
                      objects_per_s=total_n / total_t, mean_parts=float(np.mean([r["mean_parts"] for r in out])),
                      mean_fies=float(np.mean([r["mean_fies"] for r in out]))))
    return out


def scene_cases(n_scenes: int, n_objects: int, sha: str) -> list[dict]:
    from funart.procgen import generate_scene

    times, placed, swept, trunc = [], [], [], []
    for s in range(n_scenes):
        t0 = time.perf_counter()
        sc = generate_scene(s, n_objects=n_objects)
        times.append(time.perf_counter() - t0)
        placed.append(len(sc.objects))
        swept.append(sum(1 for o in sc.objects for p in o.parts if p.joint.limits is not None))
        trunc.append(len(sc.source["truncations"]))
    return [record(f"scene/n{n_objects}", {"scenes": n_scenes, "n_objects": n_objects}, times, sha,
                   mean_placed=float(np.mean(placed)), mean_swept_parts=float(np.mean(swept)),
                   mean_truncated=float(np.mean(trunc)))]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="tiny run: 2 seeds per category, 1 scene")
    ap.add_argument("--seeds", type=int, default=10, help="seeds per category")
    ap.add_argument("--scenes", type=int, default=5, help="scenes to compose")
    ap.add_argument("--objects", type=int, default=6, help="objects per scene")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_procgen.json")
    args = ap.parse_args(argv)
    seeds = list(range(2 if args.smoke else args.seeds))
    sha = git_sha()
    records = object_cases(seeds, sha) + scene_cases(1 if args.smoke else args.scenes, 4 if args.smoke else args.objects, sha)
    print(f"{'case':<30} {'n':>3} {'median ms':>10} {'p90 ms':>9} {'obj/s':>7} {'parts':>6} {'FIEs':>5}  extra")
    for r in records:
        extra = ""
        if r["name"].startswith("scene/"):
            extra = f"placed {r['mean_placed']:.1f}, swept {r['mean_swept_parts']:.1f}, truncated {r['mean_truncated']:.1f}"
        elif "mean_triangles" in r:
            extra = f"{r['mean_triangles']:.0f} tris"
        ops = f"{r['objects_per_s']:7.1f}" if "objects_per_s" in r else " " * 7
        parts = f"{r['mean_parts']:6.1f}" if "mean_parts" in r else " " * 6
        fies = f"{r['mean_fies']:5.1f}" if "mean_fies" in r else " " * 5
        print(f"{r['name']:<30} {r['n']:>3} {1e3 * r['median_s']:10.1f} {1e3 * r['p90_s']:9.1f} {ops} {parts} {fies}  {extra}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    from funart.fsio import atomic_write_text

    atomic_write_text(args.out, "\n".join(json.dumps(r) for r in records) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
