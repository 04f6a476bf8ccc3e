"""Checking third-party twins as given: PartNet-Mobility URDFs through ``funart.twins``.

Each object's ``mobility.urdf`` is read as a user's twin (its collision elements are the
PartNet-Mobility part meshes, whole and mostly non-convex) and checked with ``check_twin``:
time per stage (read, convexity, sweeps, defect search), how many collision meshes are not
convex or flat, the defects found and the worst penetration per object. PartNet-Mobility models
are in normalised units (diagonal ~2), not metres: "mm" below are 1e-3 units. With
``--redecompose`` every object is also checked on FunArt's CoACD decomposition of its visual
meshes (FAST_CONFIG, cached in ``--cache``), the alternative a user has today, for the ratio.

    python benchmarks/bench_twins.py                  # pm-val (15 objects)
    python benchmarks/bench_twins.py --smoke          # 2 objects
    python benchmarks/bench_twins.py --ids 45213 --redecompose --cache /work/cache/twins/coacd
    python benchmarks/bench_twins.py --pair --cache DIR   # one procedural cabinet, convex vs whole-mesh collision
    python benchmarks/bench_twins.py --tracking-overhead  # sweeps with / without recording overlapping pairs

One JSON line per object, then a table. Times are wall-clock on a shared machine: noisy.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, git_sha  # noqa: E402


def run_one(urdf: Path, redecompose: bool, cache: Path | None) -> dict:
    from dataclasses import replace

    from funart.export.collision import FAST_CONFIG
    from funart.twins import load_twin
    from funart.twins.check import TwinCheckConfig, check_twin

    t0 = time.perf_counter()
    twin = load_twin(urdf)
    load_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    tr = check_twin(twin)
    total = time.perf_counter() - t1
    codes = Counter(w.code for w in tr.warnings)
    worst = max((p.max_m for j in tr.report.joints for p in j.penetrations), default=0.0)
    row = {
        "object": urdf.parent.name, "links": len(twin.links), "joints": len(tr.report.joints), "not_checked": len(twin.not_checked),
        "collision_meshes": len(tr.convexity), "nonconvex": sum(c.nonconvex for c in tr.convexity.values()), "flat": codes.get("flat_collision", 0),
        "defects": len(tr.defects), "flagged_joints": sum(1 for j in tr.report.joints if j.flags), "worst_penetration_mm": 1000 * worst,
        "defect": None if not tr.defects else {"link": tr.defects[0].link, "mesh": tr.defects[0].mesh, "hull_mm": 1000 * tr.defects[0].worst.hull_penetration_m,
                                               "real_mm": 1000 * tr.defects[0].worst.mesh_penetration_m, "partner": tr.defects[0].worst.partner_link},
        "warnings": dict(codes), "load_s": load_s, "check_s": total,
        **{k: tr.report.timings.get(k, 0.0) for k in ("convexity_s", "build_s", "sweep_s", "defects_s")},
    }
    if redecompose:
        t2 = time.perf_counter()
        re = check_twin(twin, replace(TwinCheckConfig(), redecompose=True, collision=FAST_CONFIG), cache_dir=cache)
        row["redecompose_s"] = time.perf_counter() - t2
        row["redecompose_worst_penetration_mm"] = 1000 * max((p.max_m for j in re.report.joints for p in j.penetrations), default=0.0)
        row["redecompose_flagged_joints"] = sum(1 for j in re.report.joints if j.flags)
    return row


def run_pair(out: Path, cache: Path | None) -> list[dict]:
    """Procedural nightstand 0 exported twice (FAST CoACD parts / whole visual meshes as collision)
    and read back in URDF, MJCF and USD: defects and the drawer's worst penetration per variant."""
    from funart.export.bundle import export_scene
    from funart.export.collision import FAST_CONFIG, CollisionResult, SceneCollision, decompose_scene
    from funart.procgen import generate_object
    from funart.scene import single_object_scene
    from funart.twins import load_twin
    from funart.twins.check import check_twin, penetration_by_partner

    scene = single_object_scene(generate_object("nightstand", 0, name="ns"))
    obj = scene.objects[0]
    convex = decompose_scene(scene, FAST_CONFIG, cache_dir=cache, progress=False)
    whole = SceneCollision({k: CollisionResult([obj.base_mesh if k[1] == "base" else obj.part(k[1]).mesh], "none") for k in convex.results})
    rows = []
    for name, collision in (("convex parts", convex), ("whole meshes", whole)):
        export_scene(scene, collision, out / name.replace(" ", "_"), validate=False, agreement=False)
        for fmt, rel in (("urdf", "urdf/ns/ns.urdf"), ("mjcf", "mjcf/scene.xml"), ("usd", "usd/scene.usda")):
            t0 = time.perf_counter()
            tr = check_twin(load_twin(out / name.replace(" ", "_") / rel))
            pen = penetration_by_partner(tr)["ns/drawer0"].get("ns__base", 0.0)
            rows.append({"variant": name, "format": fmt, "collision_elements": len(tr.twin.geometry), "defects": len(tr.defects),
                         "drawer_vs_carcass_mm": 1000 * pen, "flags": list(tr.report.joint("ns", "drawer0").flags),
                         "seconds": time.perf_counter() - t0})
    return rows


def tracking_overhead(repeats: int = 7) -> list[dict]:
    """Sweep time with and without recording overlapping pairs (``JointProbe._track``), side by
    side, on the worst case: a part of 20 x 20 cell boxes resting 2 mm deep in 20 x 20 cells."""
    import mujoco

    from funart.sim_check.model import SimModel
    from funart.sim_check.sweep import JointProbe, sweep_joint

    c = 0.02
    spec = mujoco.MjSpec()
    spec.compiler.degree = False

    def add_boxes(body, prefix: str, z0: float) -> None:
        for k, (i, j) in enumerate((i, j) for i in range(20) for j in range(20)):
            m = spec.add_mesh(name=f"{prefix}__hull{k}")
            lo = np.array([i * c, j * c, z0])
            corners = lo + c * np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
            m.uservert = corners.ravel().tolist()
            body.add_geom(name=f"{prefix}__hull{k}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{prefix}__hull{k}")

    base = spec.worldbody.add_body(name="o__base")
    add_boxes(base, "o__base", -c)
    part = base.add_body(name="o__p", mass=1.0, inertia=[0.01, 0.01, 0.01], explicitinertial=True)
    part.add_joint(name="o__p", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    add_boxes(part, "o__p", -0.002)
    sim = SimModel(spec)
    track, rows = JointProbe._track, []
    try:
        for _ in range(repeats):
            times, pairs = {}, 0
            for mode, fn in (("with", track), ("without", lambda self, *a: None)):
                JointProbe._track = fn
                t0 = time.perf_counter()
                sweep = sweep_joint(sim, "o", "p", 0.0, 0.05)
                times[mode] = time.perf_counter() - t0
                pairs = max(pairs, len(sweep.penetrations))
            rows.append({"with_ms": 1000 * times["with"], "without_ms": 1000 * times["without"], "ratio": times["with"] / times["without"],
                         "pairs": pairs, "samples": sweep.n_samples})
    finally:
        JointProbe._track = track
    return rows


def main() -> int:
    from funart.eval.splits import PM_HELDOUT_IDS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=REPO.parent / "shared" / "data" / "partnet-mobility")
    ap.add_argument("--ids", nargs="+", default=None, help="object ids (default: pm-val)")
    ap.add_argument("--smoke", action="store_true", help="two objects")
    ap.add_argument("--redecompose", action="store_true", help="also check FunArt's CoACD decomposition (slow; use --cache)")
    ap.add_argument("--cache", type=Path, default=None)
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    ap.add_argument("--pair", action="store_true", help="only the procedural convex / whole-mesh pair (no PartNet-Mobility)")
    ap.add_argument("--out", type=Path, default=Path("/tmp/funart_bench_twins"), help="where --pair writes its exports")
    ap.add_argument("--tracking-overhead", action="store_true", help="only the cost of recording overlapping pairs in sweeps")
    args = ap.parse_args()
    if args.tracking_overhead:
        rows = tracking_overhead()
        for r in rows:
            print(json.dumps(r))
        print(f"median ratio with / without recording: {np.median([r['ratio'] for r in rows]):.3f} "
              f"(range {min(r['ratio'] for r in rows):.2f}-{max(r['ratio'] for r in rows):.2f}, {len(rows)} pairs of runs)")
        return 0
    if args.pair:
        rows = run_pair(args.out, args.cache)
        print("| variant | format | collision elements | defects | drawer vs carcass, worst penetration (mm) | drawer flags | check s |")
        print("|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['variant']} | {r['format']} | {r['collision_elements']} | {r['defects']} | {r['drawer_vs_carcass_mm']:.1f} | "
                  f"{', '.join(r['flags']) or '-'} | {r['seconds']:.2f} |")
        return 0
    ids = args.ids or list(PM_HELDOUT_IDS[:2] if args.smoke else PM_HELDOUT_IDS)
    if not (args.root / "INDEX.tsv").is_file():
        print(f"no PartNet-Mobility objects at {args.root}", file=sys.stderr)
        return 2
    sha, rows = git_sha(), []
    for oid in ids:
        row = run_one(args.root / oid / "mobility.urdf", args.redecompose, args.cache)
        row.update(sha=sha, bench="twins")
        rows.append(row)
        print(json.dumps(row, default=float), flush=True)
    head = "| object | joints | collision meshes | not convex | flat | defects | flagged joints | worst pen. (mm) | read s | convexity s | compile s | sweeps s | defects s |"
    print("\n" + head)
    print("|" + "---|" * (head.count("|") - 1))
    for r in rows:
        print(f"| {r['object']} | {r['joints']} | {r['collision_meshes']} | {r['nonconvex']} | {r['flat']} | {r['defects']} | {r['flagged_joints']} | "
              f"{r['worst_penetration_mm']:.0f} | {r['load_s']:.2f} | {r['convexity_s']:.2f} | {r['build_s']:.2f} | {r['sweep_s']:.2f} | {r['defects_s']:.2f} |")
    if args.json:
        args.json.write_text("\n".join(json.dumps(r, default=float) for r in rows) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
