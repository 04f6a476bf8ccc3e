"""``funart run`` (RGB-D sequence -> verified twin) and ``funart demo`` (the README's first command)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from funart import exit_codes
from funart.cli import command, existing_path
from funart.cli_options import add_predictor_options, add_repair_option, config_default
from funart.commands.capture import add_segmenter_option
from funart.commands.sequence_options import add_sequence_options, sequence_fields
from funart.outputs import add_output

DEMO_OUTPUTS = ("ground_truth", "sequence", "run")


def _add_run_options(p: argparse.ArgumentParser) -> None:
    add_predictor_options(p)
    p.add_argument("--voxel-size", type=float, default=config_default("voxel_size_m"), help="TSDF voxel size in m")
    add_segmenter_option(p)
    p.add_argument("--min-frames", type=int, default=config_default("min_frames_seen"), help="drop objects seen in fewer frames")
    p.add_argument("--decoder-only", action="store_true",
                   help="use the learned decoder's parts alone (default: merged with the geometric rules' parts, funart.model.ensemble)")
    p.add_argument("--no-sim", action="store_true", help="skip the MuJoCo joint sweeps")
    add_repair_option(p)
    p.add_argument("--cache", default=None, help="stage cache folder (default: OUT_DIR.cache)")
    p.add_argument("--quiet", action="store_true", help="no progress output")


def _config(args: argparse.Namespace):
    from funart.pipeline import RunConfig

    return RunConfig(
        device=args.device, backbone=args.backbone, weights=args.weights, preset=args.preset, resolution=args.resolution,
        voxel_size_m=args.voxel_size, segmenter=args.segmenter, min_frames_seen=args.min_frames, min_score=args.min_score, sim=not args.no_sim,
        repair=args.repair,
        decoder_only=args.decoder_only, cache_dir=args.cache, progress=not args.quiet,
        **sequence_fields(args), force=getattr(args, "force", False),
    )


def _configure_run(p: argparse.ArgumentParser) -> None:
    p.add_argument("sequence", type=existing_path, help="RGB-D sequence folder (FunArt, ScanNet, ScanNet++, TUM or Replica layout)")
    add_output(p, "--out", required=True, help="output folder (written atomically; see --overwrite)")
    _add_run_options(p)
    add_sequence_options(p)


@command("run", "Posed RGB-D frames -> functional scene graph + URDF/MJCF/USD twins checked in MuJoCo + report", _configure_run)
def run(args: argparse.Namespace) -> int:
    from funart.pipeline import print_summary, run_pipeline

    result = run_pipeline(args.sequence, args.out, _config(args))
    print_summary(result)
    return exit_codes.VERDICT_EXIT[result.report["verdict"]["status"]]


def _configure_demo(p: argparse.ArgumentParser) -> None:
    add_output(p, "--out", kind="parent", children=DEMO_OUTPUTS, default=Path("out/demo"),
               help="demo folder: ground_truth/, sequence/ and run/ are written in it (default out/demo)")
    p.add_argument("--seed", type=int, default=0, help="scene seed")
    p.add_argument("--objects", type=int, default=3, help="objects in the generated scene")
    p.add_argument("--frames", type=int, default=40, help="virtual capture frames")
    p.add_argument("--width", type=int, default=320, help="capture width in pixels")
    p.add_argument("--height", type=int, default=240, help="capture height in pixels")
    _add_run_options(p)


@command("demo", "Generate a scene, capture it virtually, run the whole pipeline on it and print where the report is", _configure_demo)
def demo(args: argparse.Namespace) -> int:
    from funart.capture import CaptureConfig, capture_to_disk
    from funart.pipeline import print_summary, run_pipeline
    from funart.procgen import generate_scene
    from funart.render import render_scene, save_png
    from funart.scene import save_scene

    out: Path = args.out
    print(f"[demo] generating scene (seed {args.seed}, {args.objects} objects)", flush=True)
    scene = generate_scene(args.seed, n_objects=args.objects)
    save_scene(scene, out / "ground_truth")
    save_png(out / "ground_truth" / "preview.png", render_scene(scene))
    print(f"[demo] capturing {args.frames} frames at {args.width}x{args.height}", flush=True)
    capture_to_disk(scene, out / "sequence", CaptureConfig(frames=args.frames, width=args.width, height=args.height, seed=args.seed), progress=not args.quiet)
    config = dataclasses.replace(_config(args), ground_truth=str(out / "ground_truth"))  # the demo knows its ground truth
    result = run_pipeline(out / "sequence", out / "run", config)
    print_summary(result)
    print(f"[demo] ground truth: {out / 'ground_truth'}  (preview.png)")
    print(f"[demo] report: {result.report_html}")
    print(f"[demo] 3D viewer: funart view {out / 'run'}")
    # the same exit code as `funart run`: a demo whose twin is not verified does not exit 0
    return exit_codes.VERDICT_EXIT[result.report["verdict"]["status"]]
