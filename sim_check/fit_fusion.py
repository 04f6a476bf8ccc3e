"""Refit the fusion coefficients (sim_check/fusion.json) on the procedural library.

    python -m funart.sim_check.fit_fusion --cache /tmp/funart_cache [--seeds 0 1 2] [--smoke]

Ground-truth joints of ``funart.procgen`` objects (every category, the given seeds) are the
correct class, their corruptions (``funart.sim_check.calibration.CORRUPTIONS``) the wrong one;
the fit is ``funart.sim_check.calibration.fit_fusion``. CoACD hulls are cached in ``--cache``.
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
from pathlib import Path

from funart.sim_check.confidence import FUSION_FILE

log = logging.getLogger(__name__)


def _git_sha() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True, cwd=Path(__file__).parent).stdout.strip()
    except Exception:
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    from funart.export.collision import FAST_CONFIG, CollisionConfig
    from funart.sim_check.calibration import fit_fusion, library_cases, procgen_library

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="procgen seeds per category")
    p.add_argument("--categories", nargs="+", default=None, help="procgen categories (default: all)")
    p.add_argument("--cache", type=Path, default=None, help="CoACD cache folder")
    p.add_argument("--out", type=Path, default=FUSION_FILE, help="where to write the coefficients")
    p.add_argument("--smoke", action="store_true", help="one seed, fast CoACD settings; writes nothing unless --out is given")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    seeds = args.seeds[:1] if args.smoke else args.seeds
    objects = procgen_library(args.categories, seeds)
    cc = FAST_CONFIG if args.smoke else CollisionConfig(timeout_s=900.0)  # CoACD is slow on a loaded machine; failures are not cached
    cases, _ = library_cases(objects, cc, args.cache)
    model = fit_fusion(cases, {"library": "funart.procgen", "categories": sorted({o.category for o in objects}), "seeds": list(seeds),
                               "collision": "FAST_CONFIG" if args.smoke else "CollisionConfig()", "git": _git_sha()})
    print(f"fitted on {model.info['n']} joints ({model.info['n_correct']} correct): a={model.a:.4f} b={model.b:.4f} "
          f"prior_logit={model.prior_logit:.4f} AUC(sim)={model.info['auc_sim']:.4f}")
    if args.smoke and args.out == FUSION_FILE:
        print("smoke run: not overwriting", FUSION_FILE)
        return 0
    model.save(args.out)
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
