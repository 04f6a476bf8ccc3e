"""Per-object prediction time of what `funart predict` runs, against the decoder alone.

    .venv/bin/python benchmarks/bench_predict.py            # 3 held-out procedural objects, 3 repeats
    .venv/bin/python benchmarks/bench_predict.py --smoke    # 1 object, 1 repeat
    .venv/bin/python benchmarks/bench_predict.py --partnet-dir ../shared/data/partnet-mobility --repeats 1
                                                            # the 15 pm-val objects instead

Cases (shipped cpu weights, native SC-VAE, CPU, --threads torch threads; `funart predict` uses
torch's default): the decoder alone at R = 64 (`--decoder-only`),
the decoder merged with the geometric rules at R = 64, and the merge at R = 128 (`funart
predict`'s default for objects with meshes). Each is ``funart.pipeline.predict_object``
end to end: voxelise the rest mesh, backbone features (no cache), the decoder, and for the
merges the rules and ``funart.model.ensemble.merge_predictions``. The rules' own time is also
timed alone (``rules``). Prints a table with the ratio to the decoder alone and writes one JSON
record per case to --out (default benchmarks/results/bench_predict.json).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from _common import git_sha, timed  # noqa: E402

OBJECTS = (("base_cabinet", 100000), ("drawer_chest", 100000), ("fridge", 100001))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--smoke", action="store_true", help="one object, one repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--partnet-dir", type=Path, default=None,
                        help="time PartNet-Mobility objects of this root (default ids: pm-val) instead of procedural ones")
    parser.add_argument("--ids", default=None, help="comma-separated PartNet-Mobility ids (with --partnet-dir)")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads (default 1)")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_predict.json")
    args = parser.parse_args(argv)

    import torch

    from funart.backbone import FeatureExtractor, load_backbone
    from funart.model.rules import GeometricConfig, predict_geometric
    from funart.eval.convert import gt_object_ovoxel
    from funart.fsio import atomic_write_text
    from funart.model.ensemble import MergeConfig
    from funart.model.inference import InferenceConfig, PartPredictor
    from funart.pipeline import DEFAULT_WEIGHTS
    from funart.pipeline.methods import DecoderMethod
    from funart.pipeline.predict import predict_object
    from funart.procgen import generate_object

    torch.set_num_threads(args.threads)
    predictor = PartPredictor.from_weights(DEFAULT_WEIGHTS, device="cpu", config=InferenceConfig())
    extractor = FeatureExtractor(load_backbone("native", device="cpu"))  # no cache dir: features are computed every time
    if args.partnet_dir is not None:
        from funart.datasets.partnet_mobility.loader import iter_partnet_mobility
        from funart.eval.splits import PM_HELDOUT_IDS

        ids = args.ids.split(",") if args.ids else list(PM_HELDOUT_IDS)
        objects = list(iter_partnet_mobility(args.partnet_dir, ids[:1] if args.smoke else ids))
    else:
        objects = [generate_object(c, s, name=f"{c}_{s}") for c, s in (OBJECTS[:1] if args.smoke else OBJECTS)]
    repeats = 1 if args.smoke else args.repeats
    cases = {"decoder alone, R = 64": (64, None), "decoder + rules, R = 64": (64, MergeConfig()),
             "decoder + rules, R = 128 (predict's default)": (128, MergeConfig())}
    sha, records = git_sha(), []
    for obj in objects:
        for name, (res, merge) in cases.items():
            method = DecoderMethod(predictor, extractor, merge)
            pred = predict_object(method, obj, res)  # also the warm-up (a resolution's first use allocates)
            times = timed(lambda: predict_object(method, obj, res), repeats, warmup=0)
            records.append({"name": name, "object": obj.name, "resolution": res, "cells": len(pred.ovoxel), "parts": len(pred.obj.parts),
                            "median_s": float(np.median(times)), "n": repeats})
        for res in (64, 128):
            ov = gt_object_ovoxel(obj, res)
            times = timed(lambda: predict_geometric(ov, obj.name, obj.category, config=GeometricConfig(surface="mesh")), repeats, warmup=1)
            records.append({"name": f"rules alone on the O-Voxel, R = {res}", "object": obj.name, "resolution": res, "cells": len(ov),
                            "median_s": float(np.median(times)), "n": repeats})
    print("| case | object | cells | parts | median s | x decoder alone |")
    print("|---|---|---|---|---|---|")
    base = {r["object"]: r["median_s"] for r in records if r["name"] == "decoder alone, R = 64"}
    for r in records:
        print(f"| {r['name']} | {r['object']} | {r['cells']} | {r.get('parts', '-')} | {r['median_s']:.2f} | {r['median_s'] / base[r['object']]:.2f} |")
    print()
    print("| case | objects | median over objects s | p90 s |")
    print("|---|---|---|---|")
    for name in dict.fromkeys(r["name"] for r in records):
        per = [r["median_s"] for r in records if r["name"] == name]
        print(f"| {name} | {len(per)} | {np.median(per):.2f} | {np.percentile(per, 90):.2f} |")
    meta = {"git": sha, "partnet_dir": str(args.partnet_dir) if args.partnet_dir else None, "machine": platform.platform(), "threads": args.threads, "smoke": args.smoke}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps({"meta": meta, "records": records}, indent=1))
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
