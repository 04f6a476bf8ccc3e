"""Verdicts on the jointed FIEs (knobs, buttons, switches, lever handles) of the shared
PartNet-Mobility objects: every object of ``--data`` folders with a jointed FIE is decomposed
(FAST_CONFIG hulls, cached) and checked; one row per FIE joint (verified / flagged / not checked,
flags or the reason) to ``--out`` as JSON, and a count table by label on stdout.

    .venv/bin/python benchmarks/check_fies.py --out /work/runs/NAME/check_fies.json
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

from _common import REPO, git_sha

from funart.datasets.partnet_mobility import load_partnet_mobility
from funart.export.collision import FAST_CONFIG, decompose_scene
from funart.scene import single_object_scene
from funart.sim_check.runner import CheckConfig, check_scene

DATA = [REPO.parent / "shared" / "data" / "partnet-mobility", REPO.parent / "shared" / "data" / "partnet-mobility-extra"]


def rows_of(folder: Path, cache: Path) -> list[dict]:
    obj = load_partnet_mobility(folder)
    if not obj.jointed_fies:
        return []
    scene = single_object_scene(obj)
    o = check_scene(scene, decompose_scene(scene, FAST_CONFIG, cache_dir=cache, progress=False), CheckConfig(include_room=False)).objects[0]
    label = {f.name: (f.label, f.joint.type) for _, f in obj.jointed_fies}
    out = [{"id": folder.name, "fie": j.part, "label": label[j.part][0], "joint": label[j.part][1],
            "verdict": "flagged" if j.flags else "verified", "flags": list(j.flags), "confidence": j.confidence} for j in o.fie_joints]
    out += [{"id": folder.name, "fie": n, "label": label[n][0], "joint": label[n][1], "verdict": "not checked", "reason": why}
            for n, why in o.fie_skipped.items()]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, nargs="*", default=DATA)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/funart_check_fies_coacd"))
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    rows = []
    for root in args.data:
        for d in sorted(p for p in root.iterdir() if (p / "mobility.urdf").is_file()):
            rows += rows_of(d, args.cache)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"commit": git_sha(), "rows": rows}, indent=1))
    count = collections.Counter((r["label"], r["verdict"]) for r in rows)
    flags = collections.Counter(f for r in rows for f in r.get("flags", []))
    print(f"{len(rows)} FIE joints on {len({r['id'] for r in rows})} objects (commit {git_sha()})")
    print("| label | verified | flagged | not checked |\n|---|---|---|---|")
    for label in sorted({r["label"] for r in rows}):
        print(f"| {label} | {count[label, 'verified']} | {count[label, 'flagged']} | {count[label, 'not checked']} |")
    print("flags:", dict(flags.most_common()))


if __name__ == "__main__":
    main()
