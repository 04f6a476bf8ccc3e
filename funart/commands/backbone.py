"""``funart backbone``: inspect SC-VAE checkpoints, build training data, train and evaluate the
native SC-VAE. torch and the backbone modules are imported inside the handlers."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from funart.cli import command, existing_path, positive_int
from funart.errors import ConfigError
from funart.outputs import add_output

log = logging.getLogger(__name__)


def _configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="backbone_command", metavar="ACTION")

    info = sub.add_parser(
        "info",
        help="describe and check an SC-VAE checkpoint pair (native or official)",
        description="Read the {name, args} JSON configs, build the architecture without allocating weights and "
        "check every key and shape of the safetensors files against it (no weights are read unless --load).",
    )
    info.add_argument("spec", nargs="?", default="native", help='"native" (assets/native_scvae) or a checkpoint folder')
    info.add_argument("--load", action="store_true", help="also load the weights (reads the whole files)")
    info.add_argument("--json", action="store_true", help="print JSON instead of a table")

    data = sub.add_parser(
        "data",
        help="convert procedural / PartNet-Mobility objects into O-Voxel training data",
        description="Plan and convert the native SC-VAE's training and held-out sets (resumable: existing files are kept).",
    )
    add_output(data, "--out", kind="work", required=True, help="data folder (train/, eval/, manifest.json; existing O-Voxels are kept)")
    data.add_argument("--resolution", type=positive_int, default=64, help="O-Voxel grid R (default 64)")
    data.add_argument("--procgen", type=int, default=300, help="procedural training objects (default 300)")
    data.add_argument("--procgen-eval", type=int, default=24, help="held-out closed, upright procedural objects (default 24)")
    data.add_argument("--procgen-eval-posed", type=int, default=24,
                      help="held-out procedural objects posed like the training data: random openings and yaw (default 24)")
    data.add_argument("--partnet", type=existing_path, default=None, help="PartNet-Mobility folder (with INDEX.tsv)")
    data.add_argument("--seed", type=int, default=0, help="data seed (default 0)")

    tr = sub.add_parser(
        "train",
        help="train (or resume) the native SC-VAE on a data folder",
        description="Train the native SC-VAE by O-Voxel reconstruction on CPU. Resumes from OUT/checkpoint when "
        "present; writes curves (csv/json/png) and the exported model OUT/model (official layout, F16).",
    )
    tr.add_argument("--data", type=existing_path, required=True, help="data folder from `funart backbone data`")
    add_output(tr, "--out", kind="work", required=True, help="run folder (resumed when it holds a checkpoint)")
    tr.add_argument("--steps", type=positive_int, default=2000, help="optimiser steps (default 2000)")
    tr.add_argument("--minutes", type=float, default=None, help="stop (checkpointed) after this much wall time")
    tr.add_argument("--lr", type=float, default=2e-3, help="peak learning rate (default 2e-3)")
    tr.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    tr.add_argument("--checkpoint-every", type=positive_int, default=100, help="steps between checkpoints")
    tr.add_argument("--threads", type=positive_int, default=1, help="torch threads (default 1: the CPU is shared)")
    tr.add_argument("--no-resume", action="store_true", help="start from scratch even if a checkpoint exists")

    ev = sub.add_parser(
        "eval",
        help="reconstruction quality of a backbone on held-out O-Voxels vs trivial baselines",
        description="Flag F1, dual-vertex error and subdivision accuracy through the encoder's structure, and "
        "voxel IoU of the structure predicted from Z alone, on a data folder's split.",
    )
    ev.add_argument("spec", help='"native" or a checkpoint folder')
    ev.add_argument("--data", type=existing_path, required=True, help="data folder from `funart backbone data`")
    ev.add_argument("--split", default="eval", help="manifest split (default eval)")
    add_output(ev, "--out", kind="file", default=None, help="write the metrics JSON here")
    ev.add_argument("--device", default="auto", help="auto | cpu | cuda (default auto)")


@command("backbone", "SC-VAE backbone: inspect checkpoints, build data, train / evaluate the native model", _configure)
def run(args: argparse.Namespace) -> int:
    handlers = {"info": _info, "data": _data, "train": _train, "eval": _eval}
    if not getattr(args, "backbone_command", None):
        raise ConfigError("funart backbone: choose an action: info, data, train or eval (see --help)")
    return handlers[args.backbone_command](args)


def _info(args: argparse.Namespace) -> int:
    from funart.backbone import features
    from funart.backbone.official import (
        check_state_dict,
        decoder_config_from_json,
        encoder_config_from_json,
        expected_tensors,
        find_checkpoints,
        read_safetensors_header,
    )
    from funart.backbone.scvae import build_decoder, build_encoder

    root = features.NATIVE_DIR if args.spec == "native" else Path(args.spec)
    enc_files, dec_files = find_checkpoints(root)
    report: dict = {"folder": str(root)}
    for name, files, cfg_fn, build in (
        ("encoder", enc_files, encoder_config_from_json, build_encoder),
        ("decoder", dec_files, decoder_config_from_json, build_decoder),
    ):
        cfg = cfg_fn(files.config)
        model = build(cfg, "meta")
        header = read_safetensors_header(files.weights)
        check_state_dict(expected_tensors(model), {k: v.shape for k, v in header.items()}, str(files.weights))
        report[name] = {
            "config": str(files.config),
            "weights": str(files.weights),
            "tensors": len(header),
            "parameters": int(sum(p.numel() for p in model.parameters())),
            "file_dtypes": sorted({v.dtype for v in header.values()}),
            "model_channels": list(cfg.model_channels),
            "num_blocks": list(cfg.num_blocks),
            "latent_channels": cfg.latent_channels,
        }
    if args.load:
        bb = features.load_backbone(args.spec, device="cpu")
        report["backbone_id"] = bb.backbone_id
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"SC-VAE checkpoints in {root}: keys and shapes OK")
        for name in ("encoder", "decoder"):
            r = report[name]
            print(
                f"  {name}: {r['tensors']} tensors, {r['parameters'] / 1e6:.2f} M params ({'/'.join(r['file_dtypes'])}), "
                f"channels {r['model_channels']}, blocks {r['num_blocks']}, latent {r['latent_channels']}"
            )
        if "backbone_id" in report:
            print(f"  backbone id {report['backbone_id'][:16]} (weights loaded)")
    return 0


def _data(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from funart.backbone.train_vae import DataConfig, build_dataset

    cfg = DataConfig(
        resolution=args.resolution, procgen_train=args.procgen, procgen_eval=args.procgen_eval,
        procgen_eval_augmented=args.procgen_eval_posed,
        partnet_dir=str(args.partnet) if args.partnet else None, seed=args.seed,
    )
    bar = tqdm(total=None, unit="obj", disable=not sys.stderr.isatty(), leave=False)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    manifest = build_dataset(args.out, cfg, progress)
    bar.close()
    splits = {s: sum(1 for i in manifest["items"] if i["split"] == s) for s in ("train", "eval")}
    print(f"{args.out}: {splits['train']} training and {splits['eval']} held-out O-Voxels at R={cfg.resolution} "
          f"({len(manifest['failed'])} failed), {manifest['build_seconds']} s")
    return 0


def _train(args: argparse.Namespace) -> int:
    from funart.backbone.train_vae import TrainConfig, split_files, train

    cfg = TrainConfig(
        steps=args.steps, lr=args.lr, seed=args.seed, checkpoint_every=args.checkpoint_every,
        max_minutes=args.minutes, threads=args.threads,
        resolution=json.loads((Path(args.data) / "manifest.json").read_text())["config"]["resolution"],
    )
    res = train(cfg, split_files(args.data, "train"), args.out, resume=not args.no_resume)
    print(f"{args.out}: {res.steps_done}/{cfg.steps} steps in {res.elapsed_s / 60:.1f} min"
          f"{' (stopped early)' if res.stopped_early else ''}, last loss {res.final_loss}; model in {args.out}/model")
    return 0


def _eval(args: argparse.Namespace) -> int:
    import torch

    from funart.backbone.features import load_backbone
    from funart.backbone.train_vae import evaluate_reconstruction, load_ovoxel, read_manifest
    from funart.fsio import atomic_write_text

    torch.set_num_threads(1)
    bb = load_backbone(args.spec, device=args.device)
    items = [it for it in read_manifest(args.data)["items"] if it["split"] == args.split]
    if not items:
        raise ConfigError(f"{args.data}: no '{args.split}' objects in manifest.json")
    ovs = {it["name"]: load_ovoxel(Path(args.data) / it["file"]) for it in items}
    metrics: dict = {"all": evaluate_reconstruction(bb, list(ovs.values()))}
    groups = sorted({it.get("group", it["kind"]) for it in items})
    for g in groups:
        metrics[g] = evaluate_reconstruction(bb, [ovs[it["name"]] for it in items if it.get("group", it["kind"]) == g])
    metrics["backbone"] = {"spec": str(args.spec), "id": bb.backbone_id}
    text = json.dumps(metrics, indent=2, sort_keys=True)
    if args.out:
        atomic_write_text(args.out, text + "\n")
    print(text)
    return 0
