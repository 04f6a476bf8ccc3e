"""How fast does each predictor variant learn masks? Train from scratch on a few objects, score on them.

    python benchmarks/fit_speed.py --work /tmp/funart_pred --variants seed pos edge mask_loss --epochs 32

A cheap probe for design choices on a CPU budget: every variant trains from scratch (seed 0, cpu
preset, one thread) on the same ``--objects`` GT-mesh training examples of
``funart train features`` for ``--epochs`` epochs (batch 4, lr 1e-3, cosine), and is then
scored on those same objects: the Hungarian-matched mask IoU per class and its share >= 0.5 on the
selected tokens. It measures fitting speed, not generalisation: a variant that cannot fit 48
objects in a few hundred steps will not fit a thousand in a CPU run. Prints a table and writes
JSON (``--out``).
"""

from __future__ import annotations

import argparse
import json
import logging
import random
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import git_sha  # noqa: E402

log = logging.getLogger("fit_speed")

# name -> (ModelConfig overrides, LossWeights overrides)
VARIANTS: dict[str, tuple[dict, dict]] = {
    "seed": ({}, {}),
    "pos": ({"position_in_tokens": True}, {}),
    "edge": ({"position_in_tokens": True, "local_context_layers": 2}, {}),
    "mask_loss": ({}, {"focal_alpha": 0.5, "dice": 5.0}),
    "bce_loss": ({}, {"focal_alpha": 0.5, "focal_gamma": 0.0, "mask_focal": 10.0, "dice": 5.0}),
}
CLASS_NAMES = ("rotational", "prismatic", "functional")


def matched_ious(model, prepared) -> dict[str, list[float]]:
    """Per class, the IoU of every GT instance's Hungarian-matched query mask (final stage)."""
    import torch

    from funart.model.criterion import Criterion
    from funart.model.losses import mask_iou
    from funart.train.data import collate

    out: dict[str, list[float]] = {c: [] for c in CLASS_NAMES}
    matcher = Criterion().matcher
    model.eval()
    with torch.no_grad():
        for i in range(0, len(prepared), 8):
            batch, targets = collate(prepared[i : i + 8])
            final = model(batch).final
            for b, (m, t) in enumerate(zip(matcher(final, targets), targets)):
                if len(m.query) == 0:
                    continue
                iou = mask_iou(final.mask_logits[b, m.query], t.masks[m.target].float())
                for c, v in zip(t.classes[m.target].tolist(), iou.tolist()):
                    out[CLASS_NAMES[c]].append(float(v))
    return out


def main(argv=None) -> int:
    import torch

    from funart.model.config import get_preset
    from funart.model.losses import LossWeights
    from funart.train.config import TrainConfig
    from funart.train.store import read_example

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--work", type=Path, default=Path("/tmp/funart_pred"), help="funart train's work folder (examples/train)")
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--objects", type=int, default=48)
    p.add_argument("--epochs", type=int, default=32)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/fit_speed.json"))
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    torch.set_num_threads(1)
    folder = args.work / "examples" / "train"
    paths = sorted(q for q in folder.glob("*.npz") if not q.name.endswith(".sel.npz") and not q.name.startswith("rc_"))
    if len(paths) < args.objects:
        raise SystemExit(f"{folder}: {len(paths)} GT-mesh examples, --objects {args.objects} wanted (run funart train prepare + features)")
    random.Random(0).shuffle(paths)
    examples = [read_example(q) for q in paths[: args.objects]]
    from functools import partial

    from funart.train.fit import SelectionTrainer, selections_in

    trainer_class = partial(SelectionTrainer, selections=selections_in(args.work, ["train"]))
    rows = []
    for name in args.variants:
        model_over, loss_over = VARIANTS[name]
        cfg = get_preset("cpu", **model_over)
        tcfg = TrainConfig(epochs=args.epochs, batch_size=4, lr=1e-3, warmup_steps=50, motion_warmup_epochs=2, seed=0,
                           device="cpu", torch_threads=1, eval_every=args.epochs, plot_every=10 * args.epochs)
        trainer = trainer_class(cfg, tcfg, LossWeights(**loss_over))
        t0 = time.perf_counter()
        result = trainer.fit(examples, None, args.work / "fit_speed" / name, resume=False)
        seconds = time.perf_counter() - t0
        ious = matched_ious(result.model, trainer.prepare(examples))
        row = {"variant": name, "model": model_over, "loss": loss_over, "steps": result.history[-1]["step"], "train_s": seconds,
               **{f"{c}_miou": float(np.mean(v)) if v else None for c, v in ious.items()},
               **{f"{c}_iou50": float(np.mean(np.array(v) >= 0.5)) if v else None for c, v in ious.items()},
               **{f"{c}_n": len(v) for c, v in ious.items()}}
        rows.append(row)
        log.info("%s", row)
    head = "| variant | steps | train s | rot mIoU | rot >= 0.5 | pri mIoU | pri >= 0.5 | FIE mIoU | FIE >= 0.5 |"
    print(head + "\n" + "|---" * 9 + "|")
    for r in rows:
        cells = [r["variant"], r["steps"], f"{r['train_s']:.0f}"] + [
            f"{r[k]:.3f}" if r[k] is not None else "n/a"
            for c in CLASS_NAMES for k in (f"{c}_miou", f"{c}_iou50")]
        print("| " + " | ".join(str(c) for c in cells) + " |")
    from funart.fsio import atomic_write_text

    atomic_write_text(args.out, json.dumps({"commit": git_sha(), "objects": args.objects, "epochs": args.epochs, "rows": rows}, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
