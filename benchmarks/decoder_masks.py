"""Mask quality of the decoder alone per GT movable part (``funart.train.mask_quality``).

    .venv/bin/python benchmarks/decoder_masks.py --weights assets/predictor/cpu.safetensors \
        --examples WORK/examples/val_pm --examples WORK/examples/train --match 'pm_*_v0_y0'

--examples: folders of stored training examples (``funart train features`` writes them under
WORK/examples/<split>); --match keeps example names matching a glob (per folder, repeatable:
the i-th --match applies to the i-th folder, missing ones keep everything). --surface-tokens N
samples N surface tokens instead of the preset's; --min-score (default 0, as accuracy.py) is the
score threshold of the kept queries; --inference FIELD=VALUE sets other InferenceConfig fields as in
decoder_inference.py (``superpoints=None``: nearest-token masks, no pooling). Prints one summary row per folder (mean
IoUs and how many parts each puts above 0.5 / 0.25) and writes the per-part rows as JSON
(--out, default benchmarks/results/decoder_masks.json).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
from _common import git_sha, inference_config, one_line_errors  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Print the table; a FunArtError (bad --inference item, unreadable example) is one stderr line, exit 2."""
    return one_line_errors("decoder_masks.py", _main, argv)


def _main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", type=Path, required=True)
    ap.add_argument("--examples", type=Path, action="append", required=True)
    ap.add_argument("--match", action="append", default=[])
    ap.add_argument("--surface-tokens", type=int, default=None)
    ap.add_argument("--min-score", type=float, default=0.0, help="InferenceConfig.min_score of the kept queries (0: as accuracy.py, the protocol ranks every query)")
    ap.add_argument("--inference", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "decoder_masks.json")
    args = ap.parse_args(argv)

    import torch

    from funart.model.inference import PartPredictor
    from funart.train.mask_quality import FIELDS, example_mask_quality, rows_as_dicts, summarise
    from funart.train.store import read_example

    torch.set_num_threads(args.threads)
    config = inference_config(args.inference, min_score=args.min_score)
    predictor = PartPredictor.from_weights(args.weights, device="cpu", config=config)
    print(f"weights {args.weights}, N = {args.surface_tokens or predictor.cfg.num_surface_tokens} surface tokens, {config}, commit {git_sha()}")
    print("| examples | parts | " + " | ".join(f"{f} mean" for f in FIELDS) + " | > 0.5: oracle / superpoint oracle / query / kept | > 0.25: query / kept |")
    print("|---" * (len(FIELDS) + 4) + "|")
    records = []
    for i, folder in enumerate(args.examples):
        pattern = args.match[i] if i < len(args.match) else "*"
        paths = sorted(p for p in folder.glob("*.npz") if not p.name.endswith(".sel.npz") and fnmatch.fnmatch(p.name[:-4], pattern))
        rows = [r for p in paths for r in example_mask_quality(predictor, read_example(p), args.surface_tokens)]
        s = summarise(rows)
        label = f"{folder} ({pattern}, {len(paths)} examples)"
        print(f"| {label} | {s.parts} | " + " | ".join(f"{s.mean[f]:.3f}" for f in FIELDS)
              + f" | {s.above_50.get('oracle', 0)} / {s.above_50.get('superpoint_oracle', 0)} / {s.above_50.get('best_query', 0)} / {s.above_50.get('best_kept', 0)}"
              + f" | {s.above_25.get('best_query', 0)} / {s.above_25.get('best_kept', 0)} |")
        records.append({"examples": str(folder), "match": pattern, "summary": s.__dict__, "parts": rows_as_dicts(rows)})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"weights": str(args.weights), "surface_tokens": args.surface_tokens, "inference": repr(config), "commit": git_sha(), "sets": records}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
