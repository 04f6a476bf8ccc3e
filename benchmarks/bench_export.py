"""Benchmark of funart.export: CoACD seconds per body (cold and cached), export / validation /
agreement time per format.

    .venv/bin/python benchmarks/bench_export.py --smoke          # demo cabinet, fast CoACD, 1 repeat
    .venv/bin/python benchmarks/bench_export.py --repeats 3      # + a procedural cabinet, default CoACD

Prints a table and writes one JSON record per case (name, params, device, median, p90, n, git
sha) to --out (default benchmarks/results/bench_export.json). "Cold" CoACD runs use an empty
cache folder each time (the subprocess start, ~0.2 s, is included); "cached" reads the entry back.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import git_sha, timed  # noqa: E402


def record(name: str, params: dict, seconds: list[float], sha: str) -> dict:
    s = np.asarray(seconds)
    return {"name": name, "params": params, "device": "cpu", "median_s": float(np.median(s)), "p90_s": float(np.percentile(s, 90)),
            "n": int(len(s)), "git_sha": sha}


def objects(smoke: bool):
    from funart.export.fixtures import demo_cabinet

    out = [("demo_cabinet", demo_cabinet())]
    if not smoke:
        try:
            from funart.procgen import generate_object

            out.append(("procgen_base_cabinet_s0", generate_object("base_cabinet", 0)))
        except Exception as exc:  # procgen is optional here
            print(f"(skipping the procedural cabinet: {exc})", file=sys.stderr)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--smoke", action="store_true", help="tiny run: demo cabinet, fast CoACD, 1 repeat")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats per case (default 3)")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_export.json")
    args = parser.parse_args(argv)

    from funart.export import FORMATS
    from funart.export.agreement import check_agreement
    from funart.export.collision import FAST_CONFIG, CollisionConfig, decompose_mesh, decompose_scene
    from funart.fsio import atomic_write_text
    from funart.scene import BASE, single_object_scene

    repeats = 1 if args.smoke else max(1, args.repeats)
    config_name, config = ("fast", FAST_CONFIG) if args.smoke else ("default", CollisionConfig())
    sha = git_sha()
    records: list[dict] = []
    for obj_name, obj in objects(args.smoke):
        scene = single_object_scene(obj)
        bodies = [(BASE, obj.base_mesh)] + [(p.name, p.mesh) for p in obj.parts]
        with tempfile.TemporaryDirectory() as cache:
            for body, mesh in bodies:
                if mesh is None:
                    continue
                params = {"object": obj_name, "body": body, "config": config_name, "faces": int(len(mesh.faces))}

                def cold(mesh=mesh):
                    with tempfile.TemporaryDirectory() as fresh:
                        cold.result = decompose_mesh(mesh, config, cache_dir=Path(fresh))

                secs = timed(cold, repeats, warmup=0)
                params["hulls"] = len(cold.result.hulls)
                params["method"] = cold.result.method
                records.append(record("coacd_cold", dict(params), secs, sha))
                decompose_mesh(mesh, config, cache_dir=Path(cache))
                records.append(record("coacd_cached", dict(params), timed(lambda mesh=mesh: decompose_mesh(mesh, config, cache_dir=Path(cache)), max(3, repeats), warmup=0), sha))
            collision = decompose_scene(scene, config, cache_dir=Path(cache), progress=False)
        n_hulls = sum(len(r.hulls) for _, r in collision.items())
        with tempfile.TemporaryDirectory() as tmp:
            paths = {}
            for fmt, spec in FORMATS.items():
                params = {"object": obj_name, "format": fmt, "hulls": n_hulls}
                out = Path(tmp) / fmt
                result_holder = {}

                def write(spec=spec, out=out):
                    result_holder["r"] = spec.write(scene, collision, out)

                records.append(record("export_write", params, timed(write, max(3, repeats), warmup=1), sha))
                paths[fmt] = result_holder["r"].path
                records.append(record("export_validate", params, timed(lambda spec=spec, fmt=fmt: spec.validate(paths[fmt]), max(3, repeats), warmup=1), sha))
            records.append(record("export_agreement", {"object": obj_name, "formats": sorted(paths)},
                                  timed(lambda: check_agreement(scene, paths), max(3, repeats), warmup=1), sha))

    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, "\n".join(json.dumps(r) for r in records) + "\n")
    print(f"{'case':<17} {'object':<24} {'body/format':<12} {'hulls':>5} {'median s':>9} {'p90 s':>9}")
    for r in records:
        p = r["params"]
        print(f"{r['name']:<17} {p['object']:<24} {p.get('body', p.get('format', '-')):<12} {p.get('hulls', ''):>5} {r['median_s']:>9.4f} {r['p90_s']:>9.4f}")
    print(f"wrote {len(records)} records to {args.out} (git {sha})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
