"""Regenerate the ablation table with one command: train every variant, score it on a split.

    .venv/bin/python benchmarks/ablations.py --smoke                      # tiny budget (minutes)
    .venv/bin/python benchmarks/ablations.py --preset cpu --backbone native --train-objects 380 \\
        --train-scenes 20 --epochs 40                                     # the real table (GPU-days on CPU)
    .venv/bin/python benchmarks/ablations.py --variants full,f0_only --epochs 10

Variants (``funart.baselines.ablations.VARIANTS``): full, funusd (plain sparse-conv encoder
trained from scratch), f0_only, svd_axis (full weights, SVD axes), absolute_origin, no_cardinal,
no_motion_warmup, no_recon_training. Every variant trains on the same examples (seeded):
``--train-objects`` procedural objects of the funart-synth-train range through the GT-mesh
route, plus (all but no_recon_training) the instances of ``--train-scenes`` composed training
scenes captured virtually and fused (TSDF-route O-Voxels labelled from the placed GT meshes).
Each is scored with ``benchmarks/accuracy.py``'s code on ``--split`` (default funart-synth-val,
GT-object setting; ``--setting both`` adds the reconstructed scenes).

``--backbone random-tiny`` uses a seeded random tiny SC-VAE (frozen random features; with the
``tiny`` preset): it exercises every switch end to end but measures the plumbing, not FunArt.
Output: ``--out`` (default benchmarks/results/ablations[_smoke]): ``ablations.json`` (meta,
budget, per-variant training record and report), ``ablations.md`` (the table).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

import accuracy  # noqa: E402
from funart.cli_options import add_predictor_options  # noqa: E402
from funart.baselines.ablations import VARIANTS, get_variant, recon_example, svd_axes  # noqa: E402
from funart.errors import ConfigError, FunArtError  # noqa: E402
from funart.eval import evaluate  # noqa: E402
from funart.eval.splits import load_split  # noqa: E402
from funart.fsio import atomic_write_text  # noqa: E402
from funart.pipeline.config import RunConfig  # noqa: E402
from funart.pipeline.reconstruction import reconstruct  # noqa: E402

log = logging.getLogger("ablations")


# ------------------------------------------------------------------------------------------------
# backbone
# ------------------------------------------------------------------------------------------------
def random_tiny_backbone(folder: Path) -> Path:
    """A seeded random tiny SC-VAE pair (decoder resolution 32, Z 4 / F0 8 channels: the tiny preset), kept between runs."""
    from funart.backbone.vae_checkpoint import export_random_tiny

    if (folder / "decoder.safetensors").is_file() or (folder / "dec.safetensors").is_file():  # dec.*: caches of older runs
        return folder
    return export_random_tiny(folder)


def make_extractor(spec: str, out: Path, device: str):
    from funart.backbone.features import FeatureExtractor, load_backbone

    path = str(random_tiny_backbone(out / "random_tiny_scvae")) if spec == "random-tiny" else spec
    backbone = load_backbone(path, device=device)
    return backbone, FeatureExtractor(backbone, cache_dir=out / "cache" / "features")


# ------------------------------------------------------------------------------------------------
# training data
# ------------------------------------------------------------------------------------------------
@dataclasses.dataclass
class Labelled:
    """One labelled training O-Voxel: its example for the frozen-feature Trainer and for FunUSD."""

    name: str
    ov: object
    example: object  # funart.train.data.TrainingExample
    route: str  # mesh | tsdf
    surface_index: np.ndarray | None = None
    """a cached FPS selection over the example's F0 rows (``--examples``), or None"""


def gt_mesh_data(objs, extractor, resolution: int) -> list[Labelled]:
    from funart.eval.convert import gt_object_ovoxel
    from funart.model.adapters import tokens_from_features
    from funart.ovoxel import transfer_labels
    from funart.train.build import instances_from_labels
    from funart.train.data import TrainingExample

    out = []
    for obj in objs:
        ov = gt_object_ovoxel(obj, resolution)
        labels = transfer_labels(ov, obj, 2.0 * ov.voxel_size_m)
        tokens = tokens_from_features(extractor(ov), ov.canonical, meta={"object": obj.name, "route": "mesh"})
        inst, pi, fi = instances_from_labels(obj, labels.part, labels.fie, ov.canonical)
        out.append(Labelled(obj.name, ov, TrainingExample(obj.name, tokens, pi, fi, inst), "mesh"))
    return out


def cached_data(work: Path, model_cfg, resolution: int) -> list[Labelled]:
    """The training examples of ``funart train`` (``<work>/examples/train``): GT-mesh examples
    (procedural + PartNet-Mobility, with their O-Voxels from ``<work>/ovox``) and the reconstructed
    ones of ``funart train recon`` (``rc_*``; their O-Voxels are not stored, so the FunUSD
    variant, which encodes O-Voxels itself, trains on the GT-mesh ones)."""
    from funart.fsio import read_npz
    from funart.ovoxel.format import read_ovoxel
    from funart.train.prepare import split_examples

    examples = split_examples(work, "train")
    out = []
    for e in examples:
        route = "tsdf" if e.name.startswith("rc_") else "mesh"
        ov_path = work / "ovox" / f"{e.name}.ovoxel.npz"
        ov = read_ovoxel(ov_path) if route == "mesh" and ov_path.is_file() else None
        if ov is not None and ov.resolution != resolution:
            raise ConfigError(f"{ov_path}: O-Voxel resolution {ov.resolution}, --resolution {resolution}")
        sel = work / "examples" / "train" / f"{e.name}.sel.npz"
        index = None
        if sel.is_file():
            cached = read_npz(sel)
            if int(cached["num_surface"].reshape(-1)[0]) < model_cfg.num_surface_tokens or int(cached["num_latent"].reshape(-1)[0]) < model_cfg.num_latent_tokens:
                raise ConfigError(f"{sel}: cached selection of {int(cached['num_surface'].reshape(-1)[0])} / {int(cached['num_latent'].reshape(-1)[0])} tokens, "
                                  f"the preset needs N = {model_cfg.num_surface_tokens} / L = {model_cfg.num_latent_tokens}; rerun funart train features")
            index = np.asarray(cached["surface_index"], np.int64)[: model_cfg.num_surface_tokens]
        out.append(Labelled(e.name, ov, e, route, index))
    return out


def recon_data(split, n_scenes: int, extractor, args) -> list[Labelled]:
    """Instances of ``n_scenes`` training scenes (seeds from the split's scene range), captured and fused."""
    from funart.eval.splits import CaptureSpec, SceneItem

    capture = CaptureSpec(12, 160, 120) if args.smoke else CaptureSpec(30, 320, 240)
    out = []
    for k in range(n_scenes):
        seed = split.scene_seeds.start + k
        item = SceneItem(f"train_scene_s{seed}", "procgen-scene", seed=seed, n_objects=args.objects_per_scene, capture=capture)
        gt = split.materialise_scene(item)
        seq = split.sequence(item, args.out / "cache" / "sequences")
        recon = reconstruct(seq, RunConfig(device=args.device, resolution=args.resolution, min_frames_seen=args.min_frames, progress=False),
                            args.cache / "stages")
        objects, ovoxels = recon.instances, recon.ovoxels
        by_name = {o.name: o for o in gt.objects}
        for inst, ov in zip(objects, ovoxels):
            gt_obj = by_name.get(inst.gt_name or "")
            if gt_obj is None or len(ov) < 32:
                continue
            ex, _ = recon_example(f"{item.id}_{gt_obj.name}", ov, gt_obj, extractor)
            out.append(Labelled(ex.name, ov, ex, "tsdf"))
    return out


# ------------------------------------------------------------------------------------------------
# one variant
# ------------------------------------------------------------------------------------------------
class ModelMethod:
    """A trained decoder + its feature extractor (``funart.pipeline.methods.DecoderMethod``),
    optionally with SVD axes (``svd_axes``)."""

    def __init__(self, name: str, model, extractor, svd: bool, min_score: float):
        from funart.model.inference import InferenceConfig, PartPredictor
        from funart.pipeline.methods import DecoderMethod

        self.name = name
        self.predictor = PartPredictor(model, "cpu", InferenceConfig(min_score=min_score))
        self.decoder = DecoderMethod(self.predictor, extractor)
        self.extractor, self.svd = extractor, svd

    def predict(self, ov, name, category, T_world_obj, surface="auto", gt=None):
        pred = self.decoder.predict(ov, name, category, T_world_obj, surface)
        if self.svd:
            pred = svd_axes(pred, ov.positions_metric())  # ov's tau is in the object frame
        return pred

    def describe(self) -> dict:
        return {"name": self.name, "preset": self.predictor.cfg.name, "svd_axes": self.svd}


def train_variant(variant, data: list[Labelled], model_cfg, train_cfg, loss, run_dir: Path, max_seconds: float | None,
                  steps: int | None = None, trainer_class=None):
    """(model, extractor or None (= the shared backbone), record).

    steps: an optimiser-step budget (the same for every variant: the epochs become
    ceil(steps / batches per epoch), so a variant with fewer examples is not given fewer steps).
    trainer_class: the Trainer to use (the cached-selection one with ``--examples``).
    """
    import math

    t0 = time.perf_counter()
    examples = [d for d in data if variant.recon_training or d.route == "mesh"]
    if variant.encoder == "funusd":
        examples = [d for d in examples if d.ov is not None]
    if not examples:
        raise ConfigError(f"variant {variant.name}: no training examples")
    if steps:
        # the motion warm-up is given in epochs of the whole data set: keep it the same share of
        # the steps for a variant that trains on fewer examples (more, shorter epochs)
        full_epochs = max(1, math.ceil(steps / math.ceil(len(data) / train_cfg.batch_size)))
        epochs = max(1, math.ceil(steps / math.ceil(len(examples) / train_cfg.batch_size)))
        train_cfg = dataclasses.replace(train_cfg, epochs=epochs, motion_warmup_epochs=train_cfg.motion_warmup_epochs * epochs / full_epochs)
    if variant.encoder == "funusd":
        from funart.baselines.funusd import EncoderConfig, FunUSDExtractor, make_example, train_funusd

        enc_cfg = EncoderConfig(latent_stride=max(2, examples[0].ov.resolution // 8))
        fx = []
        for d in examples:
            # the cached selection indexes the example's F0 rows; valid when they are this O-Voxel's cells
            same_cells = (d.surface_index is not None and len(d.example.tokens.f0_pos) == len(d.ov)
                          and np.allclose(d.example.tokens.f0_pos, d.ov.positions_canonical(), atol=1e-4))
            cached = d.surface_index if same_cells else None
            fx.append(make_example(d.name, d.ov, d.example.instances, d.example.part_instance, d.example.fie_instance, model_cfg,
                                   enc_cfg.latent_stride, surface_index=cached))
        encoder, model, history = train_funusd(fx, model_cfg, train_cfg, loss, enc_cfg, max_seconds)
        extractor = FunUSDExtractor(encoder)
    else:
        from funart.train.loop import Trainer

        trainer = (trainer_class or Trainer)(model_cfg, train_cfg, loss)
        result = trainer.fit([d.example for d in examples], None, run_dir, resume=False)
        model, history, extractor = result.model.eval(), result.history, None
    record = {"train_seconds": time.perf_counter() - t0, "examples": len(examples), "epochs": train_cfg.epochs, "motion_warmup_epochs": train_cfg.motion_warmup_epochs,
              "examples_tsdf": sum(d.route == "tsdf" for d in examples), "epochs_run": len(history),
              "steps_run": history[-1].get("step") if history else 0, "final_train_loss": history[-1].get("train_total") if history else None}
    return model, extractor, record


def headline(report) -> dict:
    r = report.to_dict()
    art = r["articulation"]
    return {
        "seg_AP": r["segmentation"]["mean"]["AP"], "seg_AP50": r["segmentation"]["mean"]["AP50"],
        "axis_AP50": art["AP50 +axis"]["mean"], "std_AP50": art["AP50 +origin+axis (standard)"]["mean"],
        "inter_AP50": (r["interactable"] or {}).get("mean", {}).get("AP50"),
        "range_recall": r["motion_range"]["all_part_recall"],
    }


def _fmt(v) -> str:
    return "-" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{100 * v:.1f}"


def column_key(split, setting: str) -> str:
    return f"{split.label} / {setting}"


def table(rows: list[dict], settings: list[str]) -> list[str]:
    cols = [("seg_AP", "AP"), ("seg_AP50", "AP50"), ("axis_AP50", "+axis"), ("std_AP50", "+origin+axis"), ("inter_AP50", "interact AP50"), ("range_recall", "range recall")]
    lines = []
    for setting in settings:
        lines += [f"### {setting}", "", "| variant | " + " | ".join(c for _, c in cols) + " | train s | examples (tsdf) | epochs | steps |",
                  "|---" * (len(cols) + 5) + "|"]
        for row in rows:
            h = row["results"].get(setting, {})
            tr = row.get("training", {})
            lines.append(f"| {row['variant']} | " + " | ".join(_fmt(h.get(k)) for k, _ in cols)
                         + f" | {tr.get('train_seconds', 0):.0f} | {tr.get('examples', '-')} ({tr.get('examples_tsdf', '-')}) | {tr.get('epochs_run', '-')} | {tr.get('steps_run', '-')} |")
        lines.append("")
    return lines


def _overrides(text: str) -> dict:
    out: dict = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--model: expected KEY=VALUE, got {item!r}")
        out[key] = int(value) if value.lstrip("-").isdigit() else float(value) if value.replace(".", "", 1).isdigit() else value
    return out


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--smoke", action="store_true", help="tiny budget: tiny preset, random tiny SC-VAE, R=32, 12 objects, 1 scene, 4 epochs, smoke split")
    ap.add_argument("--variants", default=",".join(v.name for v in VARIANTS))
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--model", default="", metavar="K=V,...", help="ModelConfig overrides of the preset, e.g. d_model=64,num_surface_tokens=512")
    ap.add_argument("--backbone", default="native", help="native, a checkpoint folder, or random-tiny")
    add_predictor_options(ap, device="cpu", min_score=0.0, only=("device", "min_score", "resolution"), min_score_help="0: the protocol ranks every query")
    ap.add_argument("--train-objects", type=int, default=76)
    ap.add_argument("--train-scenes", type=int, default=4)
    ap.add_argument("--objects-per-scene", type=int, default=3)
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--batch-size", type=int, default=4)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--motion-warmup-epochs", type=float, default=None, help="motion-loss warm-up (default max(0.1 * epochs, 0.5))")
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads (1 is fastest on a busy machine)")
    ap.add_argument("--max-minutes", type=float, default=None, help="FunUSD: stop training after this long")
    ap.add_argument("--examples", type=Path, default=None, metavar="WORK",
                    help="train on funart train's cached examples in WORK (GT-mesh + rc_* reconstructed) instead of building --train-objects / --train-scenes")
    ap.add_argument("--steps", type=int, default=None, help="about the same optimiser-step budget for every variant: epochs = ceil(steps / batches per epoch) (overrides --epochs; the steps run are recorded)")
    ap.add_argument("--split", default="funart-synth-val", help="one split or several, comma-separated (e.g. funart-synth-val,pm-val)")
    ap.add_argument("--setting", default="gt-objects", choices=["gt-objects", "reconstructed", "both"])
    ap.add_argument("--eval-limit", type=int, default=None, help="score at most this many split items per setting")
    ap.add_argument("--min-frames", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    if args.steps is not None and args.steps < 1:
        ap.error(f"--steps {args.steps}: expected a positive number of optimiser steps")
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, format="%(message)s")
    if args.smoke:
        args.preset, args.backbone, args.resolution = "tiny", "random-tiny", 32
        args.train_objects, args.train_scenes, args.objects_per_scene, args.epochs = 12, 1, 1, 4
    args.out = args.out or REPO / "benchmarks" / "results" / ("ablations_smoke" if args.smoke else "ablations")
    args.cache = args.out / "cache"
    args.rescore_sim, args.limit = False, args.eval_limit
    variants = [get_variant(v.strip()) for v in args.variants.split(",") if v.strip()]
    for v in variants:
        if v.reuse and v.reuse not in {w.name for w in variants}:
            raise ConfigError(f"variant {v.name} reuses the weights of {v.reuse}: add it to --variants")

    from funart.model.config import get_preset
    from funart.model.losses import LossWeights
    from funart.train.config import TrainConfig

    t_start = time.perf_counter()
    backbone, extractor = make_extractor(args.backbone, args.out, args.device)
    base_model = get_preset(args.preset, **_overrides(args.model))
    if (backbone.f0_channels, backbone.latent_channels) != (base_model.f0_dim, base_model.z_dim):
        raise ConfigError(f"preset {args.preset!r} expects F0 {base_model.f0_dim} / Z {base_model.z_dim} channels, backbone {args.backbone} gives "
                          f"{backbone.f0_channels} / {backbone.latent_channels}")
    train_split = load_split("funart-synth-train")
    t0 = time.perf_counter()
    trainer_class = None
    if args.examples:
        from functools import partial

        from funart.train.fit import SelectionTrainer, selections_in

        data = cached_data(args.examples, base_model, args.resolution)
        trainer_class = partial(SelectionTrainer, selections=selections_in(args.examples, ["train", "val_pg", "val_pm"]))
        t1 = time.perf_counter()
    else:
        data = gt_mesh_data(train_split.train_objects(args.train_objects), extractor, args.resolution)
        t1 = time.perf_counter()
        if any(v.recon_training for v in variants) and args.train_scenes:
            data += recon_data(train_split, args.train_scenes, extractor, args)
    t2 = time.perf_counter()
    log.info("training data: %d GT-mesh (%.0f s) + %d reconstructed (%.0f s) examples", sum(d.route == "mesh" for d in data), t1 - t0,
             sum(d.route == "tsdf" for d in data), t2 - t1)
    warmup_steps = min(100, args.steps // 10) if args.steps else min(20, args.epochs)
    motion_epochs = args.motion_warmup_epochs if args.motion_warmup_epochs is not None else max(0.1 * args.epochs, 0.5)
    base_train = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, warmup_steps=warmup_steps,
                             motion_warmup_epochs=motion_epochs, seed=args.seed, device=args.device, torch_threads=args.threads,
                             eval_every=args.epochs, checkpoint_every=args.epochs, plot_every=args.epochs)
    splits = [load_split(name.strip(), smoke=args.smoke) for name in args.split.split(",") if name.strip()]
    settings = ["gt-objects", "reconstructed"] if args.setting == "both" else [args.setting]
    columns = [(split, setting) for split in splits for setting in settings]
    # the commit and time of the code that runs (read now: the working tree may move on during a long run)
    meta = accuracy.meta(argparse.Namespace(argv=argv, resolution=args.resolution), splits[0], accuracy.OracleMethod())
    meta["splits"] = [{"name": sp.label, "fingerprint": sp.fingerprint} for sp in splits]
    trained: dict[str, tuple] = {}
    rows = []
    for v in variants:
        log.info("variant %s: %s", v.name, v.description)
        row: dict = {"variant": v.name, "description": v.description, "results": {}}
        try:
            if v.reuse:
                model, fx, record = trained[v.reuse]
                row["training"] = {**record, "reused": v.reuse}
            else:
                model, fx, record = train_variant(v, data, v.model_config(base_model), v.train_config(base_train), v.loss_weights(LossWeights()),
                                                  args.out / "runs" / v.name, None if args.max_minutes is None else 60 * args.max_minutes,
                                                  steps=args.steps, trainer_class=trainer_class)
                trained[v.name] = (model, fx, record)
                row["training"] = record
            method = ModelMethod(v.name, model, fx or extractor, v.axis_source == "svd", args.min_score)
            for split, setting in columns:
                res = accuracy.run_gt_objects(split, method, args) if setting == "gt-objects" else accuracy.run_reconstructed(split, method, args)
                report = evaluate(res.scenes, setting=setting)
                key = column_key(split, setting)
                row["results"][key] = headline(report)
                row.setdefault("reports", {})[key] = report.to_dict()
                row.setdefault("errors", []).extend(res.errors)
        except FunArtError as exc:
            row["error"] = str(exc)
            log.error("variant %s failed: %s", v.name, exc)
        rows.append(row)
    meta["method"] = {"name": "ablations", "preset": args.preset, "backbone": backbone.describe()}
    budget = {k: getattr(args, k) for k in ("preset", "model", "backbone", "resolution", "train_objects", "train_scenes", "objects_per_scene", "epochs",
                                           "steps", "batch_size", "lr", "motion_warmup_epochs", "seed", "max_minutes")}
    budget["examples"] = str(args.examples) if args.examples else None
    budget["total_seconds"] = time.perf_counter() - t_start
    lines = [f"# Ablations on {', '.join(sp.label for sp in splits)}", "", f"`{meta['command']}`  ", f"commit {meta['git_commit']}, {meta['date_utc']}, {meta['machine']['node']} "
             f"({meta['machine']['cpus']} CPUs)  ", "budget: " + ", ".join(f"{k}={v}" for k, v in budget.items()), ""]
    if args.backbone == "random-tiny":
        lines += ["Random tiny SC-VAE features: this table checks that every switch trains and scores, not FunArt's accuracy.", ""]
    lines += table(rows, [column_key(sp, st) for sp, st in columns])
    print("\n".join(lines))
    out = {"schema": "funart.ablations", "version": 1, "meta": meta, "budget": budget, "variants": rows}
    atomic_write_text(args.out / "ablations.json", json.dumps(out, indent=1, default=accuracy.json_default).replace("NaN", "null"))
    atomic_write_text(args.out / "ablations.md", "\n".join(lines) + "\n")
    return 0 if not any("error" in r for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
