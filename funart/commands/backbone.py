"""``funart backbone``: inspect SC-VAE checkpoints, build training data, train and evaluate the
native SC-VAE. torch and the backbone modules are imported inside the handlers."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from funart.cli import command, existing_path, positive_int
from funart.cli_options import add_predictor_options
from funart.errors import ConfigError
from funart.outputs import add_output

log = logging.getLogger(__name__)


def _int_list(text: str) -> tuple[int, ...]:
    try:
        out = tuple(int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(f"expected positive integers, got {text!r}")
    return out


def _add_data_option(p: argparse.ArgumentParser, resolution: bool = False) -> None:
    """--data (a folder from `funart backbone data`) and, for actions on one grid, --resolution."""
    p.add_argument("--data", type=existing_path, required=True, help="data folder from `funart backbone data`")
    if resolution:
        p.add_argument("--resolution", type=positive_int, default=64, help="which of the folder's resolutions (default 64)")


def _configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="backbone_command", metavar="ACTION")

    info = sub.add_parser(
        "info",
        help="describe and check an SC-VAE checkpoint pair (native or official)",
        description="Read the {name, args} JSON configs, build the architecture without allocating weights and "
        "check every key and shape of the safetensors files against it (no weights are read unless --load).",
    )
    info.add_argument("spec", nargs="?", default="native", help='"native" (assets/native_scvae), "native-v2" or a checkpoint folder')
    info.add_argument("--load", action="store_true", help="also load the weights (reads the whole files)")
    info.add_argument("--json", action="store_true", help="print JSON instead of a table")

    data = sub.add_parser(
        "data",
        help="build the native SC-VAE's O-Voxel data: procedural, PartNet-Mobility and virtual scans",
        description="Plan and convert the native SC-VAE's training and held-out sets at every resolution "
        "(resumable and extendable: units already built are kept; see funart.backbone.vae_data).",
    )
    add_output(data, "--out", kind="work", required=True, help="data folder (r<R>/, units/, manifest.json; units already built are kept)")
    data.add_argument("--resolutions", type=_int_list, default=(64, 128), help="O-Voxel grids R (default 64,128)")
    data.add_argument("--procgen", type=int, default=600, help="procedural training objects (default 600)")
    data.add_argument("--procgen-eval", type=int, default=24, help="held-out closed, upright procedural objects (default 24)")
    data.add_argument("--procgen-eval-posed", type=int, default=24,
                      help="held-out procedural objects posed like the training data: random openings and yaw (default 24)")
    data.add_argument("--partnet", type=existing_path, default=None, help="PartNet-Mobility folder (with INDEX.tsv); "
                      "pm-val objects are held out")
    data.add_argument("--partnet-extra", type=existing_path, default=None,
                      help="PartNet-Mobility-extra folder (pm-extra-val objects are held out)")
    data.add_argument("--partnet-poses", type=int, default=4, help="GT poses per PM training object (default 4: closed + 3 opened)")
    data.add_argument("--partnet-scans", type=int, default=2, help="virtual scans per PM training object (default 2)")
    data.add_argument("--partnet-val-scans", type=int, default=1, help="virtual scans per pm-val object (default 1)")
    data.add_argument("--procgen-scan-scenes", type=int, default=30, help="scanned procedural training scenes (default 30)")
    data.add_argument("--kinds", type=lambda t: tuple(t.split(",")), default=None,
                      help="build only units of these kinds this time (procgen,partnet,scan_object,scan_scene); the rest stays pending")
    data.add_argument("--seed", type=int, default=0, help="data seed (default 0)")
    data.add_argument("--quiet", action="store_true", help="no progress bar or info lines")

    tr = sub.add_parser(
        "train",
        help="train (or resume) a native SC-VAE on a data folder",
        description="Train a native SC-VAE by O-Voxel reconstruction on CPU. Resumes from OUT/checkpoint when present "
        "(more --steps stretch the schedule; new training items in DATA start a new data segment); writes curves "
        "(csv/json/png), held-out eval curves and the exported model OUT/model (official layout, F16).",
    )
    _add_data_option(tr)
    add_output(tr, "--out", kind="work", required=True, help="run folder (resumed when it holds a checkpoint)")
    tr.add_argument("--arch", default="v2", help="native architecture (funart.backbone.native.ARCHITECTURES; default v2)")
    tr.add_argument("--steps", type=positive_int, default=2000, help="optimiser steps (default 2000)")
    tr.add_argument("--minutes", type=float, default=None, help="stop (checkpointed) after this much wall time in total")
    tr.add_argument("--lr", type=float, default=1e-3, help="peak learning rate (default 1e-3)")
    tr.add_argument("--warmup", type=int, default=100, help="warm-up steps (default 100)")
    tr.add_argument("--resolution", type=positive_int, default=64, help="base resolution R (default 64)")
    tr.add_argument("--fine-resolution", type=positive_int, default=None, help="second resolution (e.g. 128)")
    tr.add_argument("--fine-from", type=int, default=0, help="step from which steps may run at --fine-resolution")
    tr.add_argument("--fine-fraction", type=float, default=0.5, help="share of those steps at --fine-resolution (default 0.5)")
    tr.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    tr.add_argument("--checkpoint-every", type=positive_int, default=50, help="steps between checkpoints (default 50)")
    tr.add_argument("--eval-every", type=int, default=250, help="steps between held-out subset evaluations (0: never)")
    tr.add_argument("--export-every", type=int, default=500, help="steps between exports of OUT/model (0: at the end only)")
    tr.add_argument("--threads", type=positive_int, default=1, help="torch threads (default 1: the CPU is shared)")
    tr.add_argument("--no-resume", action="store_true", help="start from scratch even if a checkpoint exists")
    tr.add_argument("--quiet", action="store_true", help="no progress bar or info lines")

    ex = sub.add_parser(
        "export", help="export a run's latest checkpoint as a model folder (also while it trains)",
        description="Write RUN/checkpoint (the latest training state) in the exported model layout "
        "({encoder,decoder}.json + F16 safetensors + training.json) at OUT, e.g. to evaluate or ship it while the run goes on.",
    )
    ex.add_argument("run", type=existing_path, help="training run folder (from `funart backbone train`)")
    add_output(ex, "--out", kind="dir", required=True, help="model folder to write (replaced atomically)")

    ev = sub.add_parser(
        "eval",
        help="reconstruction quality of a backbone on held-out O-Voxels vs trivial baselines",
        description="Flag F1, dual-vertex error and subdivision accuracy through the encoder's structure, and "
        "voxel IoU of the structure predicted from Z alone, on a data folder's split.",
    )
    ev.add_argument("spec", help='"native" or a checkpoint folder')
    _add_data_option(ev, resolution=True)
    ev.add_argument("--split", default="eval", help="manifest split (default eval)")
    add_output(ev, "--out", kind="file", default=None, help="write the metrics JSON here")
    add_predictor_options(ev, only=("device",))

    pr = sub.add_parser(
        "probe",
        help="linear probes of movable-part / FIE membership from frozen features, and FIE token coverage (pm-val)",
        description="Per-voxel logistic regression from frozen F0 (and from the raw O-Voxel input, the floor) to "
        "movable-part and FIE membership: trained on a data folder's PartNet-Mobility training objects, scored on "
        "pm-val GT objects and scans (funart.backbone.probe).",
    )
    pr.add_argument("backbones", nargs="+", help='backbones to probe: "native" or checkpoint folders, optionally LABEL=SPEC')
    _add_data_option(pr, resolution=True)
    pr.add_argument("--cache", type=Path, default=None, help="feature cache folder")
    add_output(pr, "--out", kind="file", default=None, help="write the results JSON here")

    cmp_ = sub.add_parser(
        "compare",
        help="everything that says whether a backbone is better: reconstruction, probes, FIE token coverage",
        description="Run eval (every group, every resolution), probe and coverage for each backbone and write "
        "OUT/report.json and OUT/report.md (funart.backbone.report).",
    )
    cmp_.add_argument("backbones", nargs="+", help='"native" or checkpoint folders, optionally LABEL=SPEC')
    _add_data_option(cmp_)
    cmp_.add_argument("--resolutions", type=_int_list, default=(64, 128), help="resolutions to evaluate (default 64,128)")
    add_output(cmp_, "--out", kind="work", required=True, help="report folder (report.json, report.md; rewritten as the comparison goes)")
    cmp_.add_argument("--cache", type=Path, default=None, help="feature cache folder")
    cmp_.add_argument("--predicted-structure", action="store_true", help="also decode from Z alone (voxel IoU; slow)")


@command("backbone", "SC-VAE backbone: inspect checkpoints, build data, train / evaluate the native model", _configure)
def run(args: argparse.Namespace) -> int:
    handlers = {"info": _info, "data": _data, "train": _train, "export": _export, "eval": _eval, "probe": _probe, "compare": _compare}
    if not getattr(args, "backbone_command", None):
        raise ConfigError("funart backbone: choose an action: info, data, train, export, eval, probe or compare (see --help)")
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

    root = features.native_dir(args.spec) if args.spec in ("native", "native-v2") else Path(args.spec)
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
    from funart.backbone.vae_data import DataConfig, build_dataset, plan_units
    from funart.progress import progress_bar

    cfg = DataConfig(
        resolutions=tuple(args.resolutions), procgen_train=args.procgen, procgen_eval=args.procgen_eval,
        procgen_eval_posed=args.procgen_eval_posed, partnet_dir=str(args.partnet) if args.partnet else None,
        partnet_extra_dir=str(args.partnet_extra) if args.partnet_extra else None, partnet_poses=args.partnet_poses,
        partnet_scans=args.partnet_scans, partnet_val_scans=args.partnet_val_scans,
        procgen_scan_scenes=args.procgen_scan_scenes, seed=args.seed,
    )
    with progress_bar(len(plan_units(cfg)), "data units", not args.quiet) as advance:
        manifest = build_dataset(args.out, cfg, lambda done, total: advance(f"{done}/{total}"), kinds=args.kinds)
    splits = {s: sum(1 for i in manifest["items"] if i["split"] == s) for s in ("train", "eval")}
    print(f"{args.out}: {splits['train']} training and {splits['eval']} held-out items at R = {list(cfg.resolutions)} "
          f"({len(manifest['failed'])} units failed, {manifest['pending_units']} pending), {manifest['build_seconds']} s")
    return 0


def _train(args: argparse.Namespace) -> int:
    from funart.backbone.native import get_architecture
    from funart.backbone.train_vae import TrainConfig, train

    cfg = TrainConfig(
        arch=get_architecture(args.arch), steps=args.steps, lr=args.lr, warmup_steps=args.warmup, seed=args.seed,
        resolution=args.resolution, fine_resolution=args.fine_resolution, fine_from_step=args.fine_from,
        fine_fraction=args.fine_fraction, checkpoint_every=args.checkpoint_every, eval_every=args.eval_every,
        export_every=args.export_every, max_minutes=args.minutes, threads=args.threads,
    )
    res = train(cfg, args.data, args.out, resume=not args.no_resume, progress=not args.quiet)
    print(f"{args.out}: {res.steps_done}/{cfg.steps} steps in {res.elapsed_s / 60:.1f} min"
          f"{' (stopped early)' if res.stopped_early else ''}, last loss {res.final_loss}; model in {args.out}/model")
    return 0


def _export(args: argparse.Namespace) -> int:
    from funart.backbone.train_vae import export_run

    step = export_run(args.run, args.out)
    print(f"{args.out}: {args.run} at step {step}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    import torch

    from funart.backbone.features import load_backbone
    from funart.backbone.vae_eval import evaluate_folder
    from funart.fsio import atomic_write_text

    torch.set_num_threads(1)
    bb = load_backbone(args.spec, device=args.device)
    metrics = evaluate_folder(bb, args.data, args.resolution, args.split)
    metrics["backbone"] = {"spec": str(args.spec), "id": bb.backbone_id, "resolution": args.resolution}
    text = json.dumps(metrics, indent=2, sort_keys=True)
    if args.out:
        atomic_write_text(args.out, text + "\n")
    print(text)
    return 0


def _labelled(specs: list[str]) -> dict[str, str]:
    out = {}
    for s in specs:
        label, _, spec = s.partition("=") if "=" in s else (s, "", s)
        if label in out:
            raise ConfigError(f"backbone label {label!r} given twice; name them LABEL=SPEC")
        out[label] = spec
    return out


def _probe(args: argparse.Namespace) -> int:
    from funart.backbone.report import probe_report
    from funart.fsio import atomic_write_text

    res = probe_report(args.data, args.resolution, _labelled(args.backbones), args.cache)
    text = json.dumps(res, indent=2, sort_keys=True)
    if args.out:
        atomic_write_text(args.out, text + "\n")
    print(text)
    return 0


def _compare(args: argparse.Namespace) -> int:
    from funart.backbone.report import compare

    md = compare(_labelled(args.backbones), args.data, tuple(args.resolutions), args.out, args.cache, args.predicted_structure)
    print(md)
    return 0
