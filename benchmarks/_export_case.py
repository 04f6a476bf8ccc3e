"""One PartNet-Mobility object through ``funart export``'s work, measured: ``python _export_case.py ID``.

Run by ``bench_export.py --partnet`` in a fresh process per object and code version (this
checkout's, or another checkout's interpreter for the baseline), so every case starts cold. It
uses only API that main's code has too. Prints one JSON object: per body the method, hull count
and why; the seconds of the decomposition and of writing + validating URDF / MJCF / USD; whether
the export report is ok; and the penetration at rest (q = 0) of each movable body into each
other body of the object, from MuJoCo's contacts, with whether the two source meshes already
intersect (the worst over all pairs, and over the pairs whose sources do not).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path


def rest_penetration(scene, collision) -> dict[str, dict]:
    """Per movable part: its deepest contact at q = 0 with each other body (m, >= 0), and whether
    the two source meshes already intersect there (then no faithful collision model can keep
    them apart; python-fcl on the triangles)."""
    import fcl
    import numpy as np

    from funart.sim_check import CheckConfig
    from funart.sim_check.runner import build_sim

    def bvh(mesh):
        model = fcl.BVHModel()
        model.beginModel(len(mesh.vertices), len(mesh.faces))
        model.addSubModel(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32))
        model.endModel()
        return fcl.CollisionObject(model)

    sim, _ = build_sim(scene, collision, CheckConfig(include_room=False))
    sim.reset()
    geoms, dist = sim.collide()
    body = sim.model.geom_bodyid[geoms] if len(geoms) else np.zeros((0, 2), dtype=np.int64)
    out = {}
    for obj in scene.objects:
        meshes = {f"{obj.name}__base": obj.base_mesh, **{f"{obj.name}__{p.name}": p.mesh for p in obj.parts}}
        for part in obj.parts:
            b = sim.part_body(obj.name, part.name)
            partners = {}
            for (g0, g1), d in zip(body, dist):
                if (g0 == b) != (g1 == b):
                    other = sim.body_names[int(g1 if g0 == b else g0)]
                    partners[other] = max(partners.get(other, 0.0), -float(d))
            rows = {}
            for other, pen in partners.items():
                a, c = meshes.get(f"{obj.name}__{part.name}"), meshes.get(other)
                overlap = bool(a is not None and c is not None and fcl.collide(bvh(a), bvh(c), fcl.CollisionRequest(), fcl.CollisionResult()))
                rows[other] = {"pen_m": max(0.0, pen), "source_overlap": overlap}
            out[part.name] = rows
    return out


def _worst(pen: dict, clean_only: bool) -> tuple[float | None, str | None]:
    best = (None, None)
    for part, rows in pen.items():
        for other, row in rows.items():
            if clean_only and row["source_overlap"]:
                continue
            if best[0] is None or row["pen_m"] > best[0]:
                best = (row["pen_m"], f"{part} / {other}")
    return (None if best[0] is None else round(1000 * best[0], 2)), best[1]


def _why(result) -> str:
    notes = getattr(result, "notes", None)  # absent in main's CollisionResult
    if notes:
        return notes[-1] if not notes[-1].startswith("thickened") else notes[-2]
    return "; ".join(result.warnings)[:160]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("object_id")
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "partnet-mobility")
    parser.add_argument("--timeout", type=float, default=None, help="CollisionConfig.timeout_s (default: the code's own)")
    args = parser.parse_args(argv)

    from funart.datasets.partnet_mobility import load_partnet_mobility
    from funart.export.bundle import export_scene
    from funart.export.collision import CollisionConfig, decompose_scene
    from funart.scene import single_object_scene

    config = CollisionConfig() if args.timeout is None else CollisionConfig(timeout_s=args.timeout)
    obj = load_partnet_mobility(args.root / args.object_id)
    scene = single_object_scene(obj)
    load_before = os.getloadavg()[0]
    t0 = time.perf_counter()
    collision = decompose_scene(scene, config, cache_dir=None, progress=False)
    t1 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            report = export_scene(scene, collision, Path(tmp) / "out")
            ok, error = bool(report.ok), None
        except Exception as exc:  # main's code can fail to write what it decomposed
            ok, error = False, f"{type(exc).__name__}: {exc}"[:300]
    t2 = time.perf_counter()
    bodies = {f"{b}": {"method": r.method, "hulls": len(r.hulls), "seconds": round(r.seconds, 3), "why": _why(r)} for (_, b), r in collision.items()}
    try:
        pen = rest_penetration(scene, collision)
    except Exception as exc:  # e.g. a body whose hulls MuJoCo cannot compile
        pen, error = {}, error or f"{type(exc).__name__}: {exc}"[:300]
    worst_mm, worst_pair = _worst(pen, clean_only=False)
    clean_mm, clean_pair = _worst(pen, clean_only=True)
    print(json.dumps({
        "id": args.object_id, "category": obj.category, "bodies": len(bodies), "hulls": sum(b["hulls"] for b in bodies.values()),
        "no_collision": [b for b, v in bodies.items() if v["hulls"] == 0], "decompose_s": round(t1 - t0, 3),
        "export_s": round(t2 - t0, 3), "ok": ok, "error": error, "per_body": bodies, "rest_penetration": pen,
        "worst_pen_mm": 0.0 if worst_mm is None and not error else worst_mm, "worst_pair": worst_pair,
        "worst_pen_no_source_overlap_mm": 0.0 if clean_mm is None and not error else clean_mm, "worst_pair_no_source_overlap": clean_pair,
        "load1": [round(load_before, 2), round(os.getloadavg()[0], 2)],
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
