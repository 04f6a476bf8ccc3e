"""`funart predict` on object folders, then each prediction against its GT (the Articulate3D
protocol on that one object + a per-part listing): the model card's done-when check.

    funart assets generate --category base_cabinet --seed 100000 --out /tmp/v/pg --no-preview
    funart assets import ../shared/data/partnet-mobility --ids 41085 --out /tmp/v/pm --no-preview
    python benchmarks/predict_check.py /tmp/v/pg/base_cabinet_100000 /tmp/v/pm/pm_41085 --out /tmp/v/pred
"""
import json, subprocess, sys, time
import numpy as np
from pathlib import Path
from funart.scene import load_scene
from funart.eval import evaluate
from funart.eval.convert import object_eval_scene
from funart.prediction_folder import read_prediction_ovoxels

ap = __import__("argparse").ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("objects", nargs="+", type=Path, help="scene folders holding one GT object each")
ap.add_argument("--out", type=Path, required=True, help="predictions go to OUT/<folder name>")
ap.add_argument("--weights", type=Path, default=None, help="predictor weights (default: funart predict's, the shipped ones)")
ap.add_argument("--decoder-only", action="store_true", help="pass --decoder-only to funart predict (the decoder's parts alone)")
args = ap.parse_args()
for src in args.objects:
    out = args.out / src.name
    t = time.perf_counter()
    cmd = [str(Path(sys.executable).with_name("funart")), "predict", str(src), "--out", str(out), "--device", "cpu"]
    cmd += (["--weights", str(args.weights)] if args.weights else []) + (["--decoder-only"] if args.decoder_only else [])
    r = subprocess.run(cmd, capture_output=True, text=True)
    print(f"$ funart predict {src} --out {out}  ({time.perf_counter() - t:.1f} s, rc {r.returncode})")
    print("  " + (r.stdout.strip().splitlines() or [""])[-1])
    if r.returncode != 0:
        sys.exit(f"funart predict failed: {r.stderr.strip()[-2000:]}")
    gt = load_scene(src).objects[0]
    graph = load_scene(out)
    pred = graph.objects[0]
    ov = read_prediction_ovoxels(out, graph)[pred.name]  # the O-Voxel the masks index (object frame), at predict's resolution
    scene = object_eval_scene(gt, ov, pred, name=gt.name, category=gt.category)
    rep = evaluate([scene]).to_dict()
    a = rep["articulation"]
    print(f"  protocol: AP50 {a['AP50']['mean']:.3f}, AP50+axis {a['AP50 +axis']['mean']:.3f}, AP50+origin {a['AP50 +origin']['mean']:.3f}, "
          f"interactable AP50 {(rep.get('interactable') or {}).get('mean', {}).get('AP50')}")
    gtm = [p for p in gt.parts if p.kind != "fixed"]
    print(f"  GT movable parts: {[(p.name, p.joint.type, p.label, [f.label for f in p.fies]) for p in gtm]}")
    for p in pred.parts:
        if p.kind == "fixed":
            continue
        best = None
        for g in gtm:
            cos = abs(float(np.dot(p.joint.axis, g.joint.axis)))
            ang = float(np.degrees(np.arccos(min(1.0, cos))))
            best = min(best or (1e9, ""), (ang, g.name))
        print(f"  pred {p.name}: {p.joint.type} label={p.label} score={p.scores.predictor:.2f} from={p.extras.get('source', 'decoder')} FIEs={[f.label for f in p.fies]} "
              f"axis err to nearest GT axis {best[0]:.1f} deg ({best[1]})")
    # mask quality: each predicted movable mask against its best-overlapping GT part (voxel IoU)
    ids = [i for i in np.unique(scene.gt_labels) if i > 0]
    for k, m in enumerate(scene.pred_masks):
        ious = [(float((m & (scene.gt_labels == i)).sum() / max((m | (scene.gt_labels == i)).sum(), 1)), int(i)) for i in ids]
        iou, gid = max(ious) if ious else (0.0, -1)
        print(f"  pred mask {k} (score {scene.pred_scores[k]:.2f}): best GT part {gid}, voxel IoU {iou:.2f}")
