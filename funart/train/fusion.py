"""``funart train fusion``: refit the fusion coefficients (sim_check/fusion.json).

    funart train fusion --cache /tmp/funart_cache [--seeds 0 1 2] [--smoke]
    funart train fusion --predictions [--weights W] [--seeds 12 13 14] --out F

Default: ground-truth joints of ``funart.procgen`` objects (every category, the given seeds) are
the correct class, their corruptions (``funart.sim_check.calibration.CORRUPTIONS``) the wrong
one; the fit (``calibration.fit_fusion``) calibrates the simulation confidence alone, and the
predictor's score enters the fused score uncalibrated. CoACD hulls are cached in ``--cache``.

``--predictions``: the predictor's own joints on procedural objects of seeds it was not
trained on (the shipped one trained on seeds 0..11 of every category), each labelled a true
positive or not by the Articulate3D protocol (``prediction_cases``), fit the two-feature fusion
``sigmoid(w0 + w1 logit(predictor) + w2 logit(sim))``. The predictions are made and verified
through ``funart.pipeline`` as ``funart run`` makes them: the decoder's parts merged with the
geometric rules' (``--decoder-only`` for the decoder alone), swept with directions resolved.
This lives in ``funart.train`` because it needs the predictor: ``funart.sim_check`` only checks.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Iterable, Sequence

from funart.errors import SimCheckError

log = logging.getLogger(__name__)

GT_SEEDS = [0, 1, 2]
PREDICTION_SEEDS = [12, 13, 14]
SHIPPED_TRAINING_SEEDS = range(12)  # assets/predictor/MODEL_CARD.md: seeds 0..11 of every category
CRITERIA = ("+origin+axis (standard)", "+origin+axis (point)", "+axis", "+origin", "none")


def procgen_library(categories: Iterable[str] | None = None, seeds: Iterable[int] = (0, 1)) -> list:
    """Procedural objects (``funart.procgen``) of every category and seed."""
    from funart.procgen import CATEGORIES, generate_object

    cats = list(categories) if categories is not None else list(CATEGORIES)
    return [generate_object(c, int(s), name=f"{c}_{s}") for c in cats for s in seeds]


def prediction_cases(objects: Sequence, method, resolution: int = 64, collision_config=None, check=None,
                     criterion: str | None = "+origin+axis (standard)") -> list:
    """Labelled predictions: one ``calibration.Case`` per swept predicted joint.

    method: a ``funart.pipeline.methods`` method, run on each GT object's O-Voxel (object frame;
    ``gt`` is passed for oracles). Label 1 = a protocol true positive at IoU 0.5 with
    ``criterion`` (``funart.eval.metrics.articulation_criteria``; None = the mask alone), judged
    after the direction was resolved, as the fused ranking sees the joint.
    """
    from funart.eval.convert import gt_object_ovoxel, object_eval_scene
    from funart.eval.metrics import true_positive_predictions
    from funart.export.collision import CollisionConfig
    from funart.pipeline.predict import predict_ovoxel
    from funart.pipeline.verification import verify, voxels_of
    from funart.scene import SceneGraph
    from funart.sim_check.calibration import Case
    from funart.sim_check.runner import CheckConfig

    cases: list = []
    for gt in objects:
        ov = gt_object_ovoxel(gt, resolution)
        prediction = predict_ovoxel(method, ov, gt.name, gt.category, gt.T_world_obj, surface="mesh", gt=gt)
        pred = prediction.obj
        if not pred.movable_parts:
            log.info("%s: no movable part predicted", gt.name)
            continue
        found = verify(SceneGraph(gt.name, [pred]), voxels=voxels_of([prediction]),
                       collision_config=collision_config or CollisionConfig(),
                       check=check or CheckConfig(include_room=False, resolve_direction=True))
        evaluated = object_eval_scene(gt, ov, pred)
        tp = true_positive_predictions(evaluated, 0.5, criterion)
        sweeps = {js.part: js for js in found.report.joints}
        for k, name in enumerate(evaluated.extras["pred_names"]):
            part = pred.part(name.split("/", 1)[1])
            js = sweeps.get(part.name)
            if js is None:  # not checked (see the report's skipped)
                continue
            cases.append(Case(
                object=gt.name, category=gt.category, part=part.name, variant="prediction", label=int(tp[k]),
                confidence=float(js.confidence), free_fraction=js.free_fraction, max_penetration_m=js.max_penetration_m,
                flags=tuple(js.flags), seconds=js.seconds, n_samples=js.n_samples, predictor=float(part.scores.predictor),
                extras={"joint_type": js.joint_type, "framed_fraction": js.notes.get("framed_fraction")},
            ))
        log.info("%s: %d predicted joints, %d true positives", gt.name, len(sweeps), int(tp.sum()))
    return cases


def configure(p: argparse.ArgumentParser) -> None:
    from funart.cli_options import add_predictor_options

    p.add_argument("--seeds", type=int, nargs="+", default=None,
                   help=f"procgen seeds per category (default {GT_SEEDS}; with --predictions {PREDICTION_SEEDS}, which the shipped predictor never saw)")
    p.add_argument("--categories", nargs="+", default=None, help="procgen categories (default: all)")
    p.add_argument("--cache", type=str, default=None, help="CoACD cache folder")
    p.add_argument("--out", type=str, default=None, help="where to write the coefficients (default: the shipped sim_check/fusion.json)")
    p.add_argument("--smoke", action="store_true", help="one seed, fast CoACD settings; writes nothing unless --out is given")
    p.add_argument("--predictions", action="store_true", help="fit on the predictor's labelled joints (two-feature fusion) instead of GT vs corrupted joints")
    add_predictor_options(p, device="cpu", only=("device", "backbone", "weights", "min_score"), min_score_help="--predictions: funart run's")
    p.add_argument("--criterion", default="+origin+axis (standard)", choices=CRITERIA, help="--predictions: the articulation criterion of a true positive ('none': the mask alone)")
    p.add_argument("--decoder-only", action="store_true", help="--predictions: the decoder's parts alone (default: merged with the geometric rules', as funart run predicts)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from funart.export.collision import FAST_CONFIG, CollisionConfig
    from funart.provenance import git_sha
    from funart.sim_check.calibration import fit_fusion, library_cases
    from funart.sim_check.confidence import FUSION_FILE

    out = Path(args.out) if args.out else FUSION_FILE
    seeds = args.seeds if args.seeds is not None else (PREDICTION_SEEDS if args.predictions else GT_SEEDS)
    seeds = seeds[:1] if args.smoke else seeds
    if args.predictions and args.weights is None and set(seeds) & set(SHIPPED_TRAINING_SEEDS):
        log.warning("seeds %s overlap the shipped predictor's training seeds 0..11: its scores there are optimistic",
                    sorted(set(seeds) & set(SHIPPED_TRAINING_SEEDS)))
    objects = procgen_library(args.categories, seeds)
    cc = FAST_CONFIG if args.smoke else CollisionConfig(timeout_s=900.0)  # CoACD is slow on a loaded machine; failures are not cached
    info = {"library": "funart.procgen", "categories": sorted({o.category for o in objects}), "seeds": list(seeds),
            "collision": "FAST_CONFIG" if args.smoke else "CollisionConfig()", "git": git_sha()}
    if args.predictions:
        from funart.pipeline.methods import DecoderMethod

        criterion = None if args.criterion == "none" else args.criterion
        method = DecoderMethod.load(args.weights, args.backbone, None, args.device, args.min_score, decoder_only=args.decoder_only)
        cases = prediction_cases(objects, method, collision_config=cc, criterion=criterion)
        info.update({"cases": "predictions", "weights": method.weights, "criterion": args.criterion, "min_score": args.min_score,
                     "parts": "decoder" if args.decoder_only else "decoder+geometric",
                     "resolution": 64, "collision": "none: mask-only parts swept on their O-Voxel cells (sim_check.cells; no CoACD)"})
    else:
        cases, _ = library_cases(objects, cc, Path(args.cache) if args.cache else None)
        info["cases"] = "gt vs corrupted"
    try:
        model = fit_fusion(cases, info)
    except SimCheckError as exc:
        raise SimCheckError(f"fit_fusion: {exc}") from None
    if model.kind == "logistic2":
        coefficients = f"w={tuple(round(x, 4) for x in model.w)} AUC(predictor)={model.info['auc_predictor']:.4f} AUC(fused)={model.info['auc_fused']:.4f}"
    else:
        coefficients = f"a={model.a:.4f} b={model.b:.4f} prior_logit={model.prior_logit:.4f}"
    print(f"fitted on {model.info['n']} joints ({model.info['n_correct']} correct): {coefficients} AUC(sim)={model.info['auc_sim']:.4f}")
    if args.smoke and out == FUSION_FILE:
        print("smoke run: not overwriting", FUSION_FILE)
        return 0
    model.save(out)
    print("wrote", out)
    return 0
