"""``python -m funart.train``: build (or load) examples and train the part predictor.

    python -m funart.train --synthetic 64 --preset tiny --epochs 20 --out runs/smoke
    python -m funart.train --procgen 400 --backbone native --preset cpu --epochs 50 --out runs/cpu
    python -m funart.train --examples cache/examples --preset cpu --out runs/cpu     # resumes runs/cpu

Procedural examples are written to OUT/examples/ (reused on the next call). A fifth of the
examples (at least one) is held out for validation. The run resumes from OUT/checkpoints/last
unless --restart is given. Outputs: see funart.train.loop.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path

from funart.errors import FunArtError


def _bool(text: str) -> bool:
    if text.lower() in ("1", "true", "yes", "on"):
        return True
    if text.lower() in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


_TYPES = {"int": int, "float": float, "str": str, "bool": _bool, "int | None": int, "float | None": float}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m funart.train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--synthetic", type=int, metavar="N", help="N planted synthetic examples (smoke runs)")
    src.add_argument("--procgen", type=int, metavar="N", help="N procedural objects through O-Voxel + backbone")
    src.add_argument("--examples", type=Path, metavar="DIR", help="a folder of stored examples (funart.train.store)")
    p.add_argument("--out", type=Path, required=True, help="run folder")
    p.add_argument("--preset", default="cpu", help="model preset (paper, cpu, tiny; default cpu)")
    p.add_argument("--backbone", default="native", help="SC-VAE for --procgen: native or a checkpoint folder")
    p.add_argument("--resolution", type=int, default=64, help="O-Voxel resolution for --procgen (default 64)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--restart", action="store_true", help="ignore an existing checkpoint in OUT")
    p.add_argument("--stop-after", type=int, default=None, metavar="E", help="train at most E epochs in this call (resumable)")
    from funart.train.config import TrainConfig

    for f in dataclasses.fields(TrainConfig):  # every TrainConfig field, e.g. --epochs, --batch-size
        if f.name == "seed":
            continue
        parse = _TYPES.get(str(f.type))
        if parse is None:
            raise TypeError(f"TrainConfig.{f.name}: no command-line parser for type {f.type}")
        p.add_argument("--" + f.name.replace("_", "-"), type=parse, default=None, help=f"TrainConfig.{f.name} (default {f.default})")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        return _run(args)
    except FunArtError as exc:
        print(f"python -m funart.train: error: {exc}", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    from funart.model.config import get_preset
    from funart.train.config import TrainConfig
    from funart.train.loop import Trainer

    cfg = get_preset(args.preset)
    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig) if getattr(args, f.name, None) is not None}
    train_cfg = dataclasses.replace(TrainConfig(seed=args.seed), **overrides)
    if args.synthetic:
        from funart.train.synthetic import synthetic_examples

        examples = synthetic_examples(args.synthetic, args.seed, f0_dim=cfg.f0_dim, z_dim=cfg.z_dim,
                                      n_points=4 * cfg.num_surface_tokens, n_latent=2 * cfg.num_latent_tokens)
    elif args.examples:
        from funart.train.store import read_examples

        examples = read_examples(args.examples)
    else:
        from funart.train.store import read_examples, write_examples

        cache = args.out / "examples"
        if cache.is_dir() and len(list(cache.glob("*.npz"))) == args.procgen:
            examples = read_examples(cache)
        else:
            from funart.backbone import FeatureExtractor, load_backbone
            from funart.train.build import procgen_examples

            fx = FeatureExtractor(load_backbone(args.backbone, device=train_cfg.device))
            examples = procgen_examples(args.procgen, args.seed, fx, resolution=args.resolution)
            write_examples(cache, examples)
    n_val = max(1, len(examples) // 5) if len(examples) > 1 else 0
    train, val = examples[n_val:], examples[:n_val]
    result = Trainer(cfg, train_cfg).fit(train, val, args.out, resume=not args.restart, stop_after=args.stop_after)
    last = result.history[-1] if result.history else {}
    print(f"{args.out}: epochs {result.start_epoch}..{len(result.history) - 1}, last train {last.get('train_total')}, val {last.get('val_total')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
