"""Benchmark of funart.export: collision seconds per body (cold and cached), export / validation /
agreement time per format; and whole PartNet-Mobility objects against another checkout's code.

    .venv/bin/python benchmarks/bench_export.py --smoke          # demo cabinet, fast settings, 1 repeat
    .venv/bin/python benchmarks/bench_export.py --repeats 3      # + a procedural cabinet, default settings
    .venv/bin/python benchmarks/bench_export.py --partnet pm-val --baseline-python ../main/.venv/bin/python

Micro mode prints a table and writes one JSON record per case (name, params, device, median, p90,
n, git sha) to --out (default benchmarks/results/bench_export.json). "Cold" runs use an empty
cache folder each time; "cached" reads the entry back.

``--partnet IDS`` (``pm-val``, ``all`` or comma-separated ids) runs each object cold through
decomposition + URDF / MJCF / USD export with validators and agreement, in a fresh process
(``_export_case.py``), and measures the worst penetration at rest of each movable body into the
rest of the object (MuJoCo contacts at q = 0). With ``--baseline-python`` the same case runs under
that interpreter too (another checkout's venv: main's code), interleaved object by object so both
see the same machine load, with ``--baseline-timeout`` as its CoACD timeout. One JSON line per
(object, code) goes to --out (default benchmarks/results/bench_export_partnet.jsonl), then a table
per object and the medians and their ratio. The machine's load is recorded with every case.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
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
    parser.add_argument("--out", type=Path, default=None, help="JSON output (default benchmarks/results/bench_export[_partnet].json[l])")
    parser.add_argument("--partnet", default=None, metavar="IDS", help="PartNet-Mobility objects: pm-val, all, or comma-separated ids")
    parser.add_argument("--root", type=Path, default=REPO.parent / "shared" / "data" / "partnet-mobility")
    parser.add_argument("--baseline-python", type=Path, default=None, help="interpreter of another checkout (e.g. ../main/.venv/bin/python)")
    parser.add_argument("--baseline-timeout", type=float, default=60.0, help="the baseline's CoACD timeout in s (default 60, as in issue 18)")
    parser.add_argument("--case-limit-s", type=float, default=7200.0, help="give up on one case after this long (default 2 h)")
    args = parser.parse_args(argv)
    if args.partnet is not None:
        return partnet(args)
    args.out = args.out or REPO / "benchmarks" / "results" / "bench_export.json"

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
                records.append(record("collision_cold", dict(params), secs, sha))
                decompose_mesh(mesh, config, cache_dir=Path(cache))
                records.append(record("collision_cached", dict(params), timed(lambda mesh=mesh: decompose_mesh(mesh, config, cache_dir=Path(cache)), max(3, repeats), warmup=0), sha))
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


def partnet_ids(spec: str, root: Path) -> list[str]:
    if spec == "pm-val":
        from funart.eval.splits import PM_HELDOUT_IDS

        return list(PM_HELDOUT_IDS)
    if spec == "all":
        return sorted(p.name for p in root.iterdir() if (p / "mobility.urdf").is_file())
    return [t.strip() for t in spec.split(",") if t.strip()]


def run_case(python: Path, object_id: str, root: Path, timeout: float | None, limit_s: float) -> dict:
    """One object in a fresh process of ``python`` (its checkout's code); the case's JSON."""
    cmd = [str(python), str(REPO / "benchmarks" / "_export_case.py"), object_id, "--root", str(root)]
    if timeout is not None:
        cmd += ["--timeout", str(timeout)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=limit_s, env=env, cwd=str(REPO))
    except subprocess.TimeoutExpired:
        return {"id": object_id, "error": f"case ran past {limit_s:g} s"}
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not lines:
        return {"id": object_id, "error": f"exit {proc.returncode}: {(proc.stderr.strip().splitlines() or [''])[-1][:300]}"}
    return json.loads(lines[-1])


def _methods(case: dict) -> str:
    counts: dict[str, int] = {}
    for body in case.get("per_body", {}).values():
        counts[body["method"]] = counts.get(body["method"], 0) + 1
    return " ".join(f"{m}:{n}" for m, n in sorted(counts.items()))


def partnet(args) -> int:
    """``--partnet``: whole objects, this checkout's code and optionally a baseline's (module docstring)."""
    from funart.fsio import atomic_write_text

    out = args.out or REPO / "benchmarks" / "results" / "bench_export_partnet.jsonl"
    codes = [("new", Path(sys.executable), None)]
    if args.baseline_python is not None:
        codes.append(("baseline", args.baseline_python, args.baseline_timeout))
    sha = git_sha()
    rows: list[dict] = []
    for object_id in partnet_ids(args.partnet, args.root):
        for code, python, timeout in codes:
            case = run_case(python, object_id, args.root, timeout, args.case_limit_s)
            case.update(code=code, git_sha=sha if code == "new" else "baseline", python=str(python))
            rows.append(case)
            print(json.dumps(case), flush=True)
            args_out = out.with_suffix(out.suffix + ".partial")
            args_out.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(args_out, "\n".join(json.dumps(r) for r in rows) + "\n")
    atomic_write_text(out, "\n".join(json.dumps(r) for r in rows) + "\n")
    out.with_suffix(out.suffix + ".partial").unlink(missing_ok=True)
    print(f"\n{'id':<7} {'code':<8} {'bodies':>6} {'hulls':>5} {'export s':>9} {'worst pen mm':>12} {'clean pen mm':>12} {'ok':>3}  methods", file=sys.stderr)
    for r in rows:
        if "error" in r and "bodies" not in r:
            print(f"{r['id']:<7} {r['code']:<8} error: {r['error']}", file=sys.stderr)
            continue
        print(f"{r['id']:<7} {r['code']:<8} {r['bodies']:>6} {r['hulls']:>5} {r['export_s']:>9.1f} {str(r['worst_pen_mm']):>12} "
              f"{str(r.get('worst_pen_no_source_overlap_mm')):>12} {'yes' if r['ok'] else 'NO':>3}  "
              f"{_methods(r)}{' (no collision: ' + ','.join(r['no_collision']) + ')' if r['no_collision'] else ''}", file=sys.stderr)
    for code, _, _ in codes:
        secs = [r["export_s"] for r in rows if r["code"] == code and "export_s" in r]
        pens = [r["worst_pen_mm"] for r in rows if r["code"] == code and r.get("worst_pen_mm") is not None]
        clean = [r["worst_pen_no_source_overlap_mm"] for r in rows if r["code"] == code and r.get("worst_pen_no_source_overlap_mm") is not None]
        bodies = [v for r in rows if r["code"] == code for v in r.get("per_body", {}).values()]
        missing = sum(len(r.get("no_collision", [])) for r in rows if r["code"] == code)
        if secs:
            print(f"{code}: median export {np.median(secs):.1f} s over {len(secs)} objects, median worst penetration "
                  f"{np.median(pens) if pens else float('nan'):.2f} mm, objects <= 5 mm: {sum(p <= 5 for p in pens)}/{len(pens)} "
                  f"(<= 5 mm where the source meshes do not intersect: {sum(p <= 5 for p in clean)}/{len(clean)}); bodies: "
                  f"{len(bodies)}, with a CoACD piece {sum(b['method'] == 'coacd' for b in bodies)}, fallback after a CoACD failure "
                  f"{sum(b['method'] == 'fallback' for b in bodies)}, without collision {missing}", file=sys.stderr)
    if len(codes) == 2:
        pairs = [(a["export_s"], b["export_s"]) for a in rows if a["code"] == "new" and "export_s" in a
                 for b in rows if b["code"] == "baseline" and b["id"] == a["id"] and "export_s" in b]
        if pairs:
            ratio = np.median([b / a for a, b in pairs])
            print(f"baseline / new export time: median ratio {ratio:.1f}x over {len(pairs)} objects", file=sys.stderr)
    print(f"wrote {len(rows)} records to {out} (git {sha}; load {os.getloadavg()[0]:.1f} at the end)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
