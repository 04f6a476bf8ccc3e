"""Refit the fusion coefficients (sim_check/fusion.json) on the procedural library.

    python -m funart.sim_check.fit_fusion --cache /tmp/funart_cache [--seeds 0 1 2] [--smoke]
    python -m funart.sim_check.fit_fusion --predictions [--weights W] [--seeds 12 13 14] --out F

Default: ground-truth joints of ``funart.procgen`` objects (every category, the given seeds) are
the correct class, their corruptions (``funart.sim_check.calibration.CORRUPTIONS``) the wrong
one; the fit (``calibration.fit_fusion``) calibrates the simulation confidence alone, and the
predictor's score enters the fused score uncalibrated. CoACD hulls are cached in ``--cache``.

``--predictions``: the predictor's own joints on procedural objects of seeds it was not
trained on (the shipped one trained on seeds 0..11 of every category), each labelled a true
positive or not by the Articulate3D protocol (``calibration.prediction_cases``), fit the
two-feature fusion ``sigmoid(w0 + w1 logit(predictor) + w2 logit(sim))``. The predictions are
made as ``funart run`` makes them: the decoder's parts merged with the geometric rules'
(``funart.model.ensemble``; ``--decoder-only`` for the decoder alone).
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
from pathlib import Path

from funart.errors import SimCheckError
from funart.sim_check.confidence import FUSION_FILE

log = logging.getLogger(__name__)

GT_SEEDS = [0, 1, 2]
PREDICTION_SEEDS = [12, 13, 14]
SHIPPED_TRAINING_SEEDS = range(12)  # assets/predictor/MODEL_CARD.md: seeds 0..11 of every category
CRITERIA = ("+origin+axis (standard)", "+origin+axis (point)", "+axis", "+origin", "none")


def _git_sha() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True, cwd=Path(__file__).parent).stdout.strip()
    except Exception:
        return "unknown"


def _predictor(weights, backbone: str, device: str, min_score: float, decoder_only: bool = False):
    """predict(ovoxel, gt_object) with the part predictor (merged with the geometric rules
    unless decoder_only, as ``funart run`` predicts), and the weights path."""
    from funart.model.ensemble import MergeConfig
    from funart.backbone import FeatureExtractor, load_backbone
    from funart.model.inference import InferenceConfig, PartPredictor
    from funart.model.pipeline import predict_ovoxel
    from funart.pipeline import DEFAULT_WEIGHTS

    weights = Path(weights) if weights else DEFAULT_WEIGHTS
    predictor = PartPredictor.from_weights(weights, device=device, config=InferenceConfig(min_score=min_score))
    extractor = FeatureExtractor(load_backbone(backbone, device=device))

    merge = None if decoder_only else MergeConfig()

    def predict(ov, gt):
        return predict_ovoxel(predictor, extractor, ov, gt.name, gt.category, gt.T_world_obj, merge=merge, surface="mesh").obj

    return predict, weights


def main(argv: list[str] | None = None) -> int:
    from funart.export.collision import FAST_CONFIG, CollisionConfig
    from funart.sim_check.calibration import fit_fusion, library_cases, procgen_library

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=None,
                   help=f"procgen seeds per category (default {GT_SEEDS}; with --predictions {PREDICTION_SEEDS}, which the shipped predictor never saw)")
    p.add_argument("--categories", nargs="+", default=None, help="procgen categories (default: all)")
    p.add_argument("--cache", type=Path, default=None, help="CoACD cache folder")
    p.add_argument("--out", type=Path, default=FUSION_FILE, help="where to write the coefficients")
    p.add_argument("--smoke", action="store_true", help="one seed, fast CoACD settings; writes nothing unless --out is given")
    p.add_argument("--predictions", action="store_true", help="fit on the predictor's labelled joints (two-feature fusion) instead of GT vs corrupted joints")
    p.add_argument("--weights", type=Path, default=None, help="--predictions: predictor weights (default: the shipped cpu preset's)")
    p.add_argument("--backbone", default="native", help="--predictions: the backbone the weights were trained on")
    p.add_argument("--criterion", default="+origin+axis (standard)", choices=CRITERIA, help="--predictions: the articulation criterion of a true positive ('none': the mask alone)")
    p.add_argument("--min-score", type=float, default=0.25, help="--predictions: the predictor's min_score (default 0.25, funart run's)")
    p.add_argument("--decoder-only", action="store_true", help="--predictions: the decoder's parts alone (default: merged with the geometric rules', as funart run predicts)")
    p.add_argument("--device", default="cpu")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    seeds = args.seeds if args.seeds is not None else (PREDICTION_SEEDS if args.predictions else GT_SEEDS)
    seeds = seeds[:1] if args.smoke else seeds
    if args.predictions and args.weights is None and set(seeds) & set(SHIPPED_TRAINING_SEEDS):
        log.warning("seeds %s overlap the shipped predictor's training seeds 0..11: its scores there are optimistic",
                    sorted(set(seeds) & set(SHIPPED_TRAINING_SEEDS)))
    objects = procgen_library(args.categories, seeds)
    cc = FAST_CONFIG if args.smoke else CollisionConfig(timeout_s=900.0)  # CoACD is slow on a loaded machine; failures are not cached
    info = {"library": "funart.procgen", "categories": sorted({o.category for o in objects}), "seeds": list(seeds),
            "collision": "FAST_CONFIG" if args.smoke else "CollisionConfig()", "git": _git_sha()}
    if args.predictions:
        from funart.sim_check.calibration import prediction_cases

        criterion = None if args.criterion == "none" else args.criterion
        predict, weights = _predictor(args.weights, args.backbone, args.device, args.min_score, args.decoder_only)
        cases = prediction_cases(objects, predict, collision_config=cc, criterion=criterion)
        info.update({"cases": "predictions", "weights": str(weights), "criterion": args.criterion, "min_score": args.min_score,
                     "parts": "decoder" if args.decoder_only else "decoder+geometric",
                     "resolution": 64, "collision": "O-Voxel cell boxes (mask-only parts; no CoACD)"})
    else:
        cases, _ = library_cases(objects, cc, args.cache)
        info["cases"] = "gt vs corrupted"
    try:
        model = fit_fusion(cases, info)
    except SimCheckError as exc:
        print(f"fit_fusion: {exc}", file=sys.stderr)
        return 2
    if model.kind == "logistic2":
        coefficients = f"w={tuple(round(x, 4) for x in model.w)} AUC(predictor)={model.info['auc_predictor']:.4f} AUC(fused)={model.info['auc_fused']:.4f}"
    else:
        coefficients = f"a={model.a:.4f} b={model.b:.4f} prior_logit={model.prior_logit:.4f}"
    print(f"fitted on {model.info['n']} joints ({model.info['n_correct']} correct): {coefficients} AUC(sim)={model.info['auc_sim']:.4f}")
    if args.smoke and args.out == FUSION_FILE:
        print("smoke run: not overwriting", FUSION_FILE)
        return 0
    model.save(args.out)
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
