"""``funart capture`` (virtual RGB-D capture of a scene) and ``funart map`` (instance TSDF map)."""

from __future__ import annotations

import argparse
import json
import logging

from funart.cli import command, existing_path, positive_float, positive_int
from funart.cli_options import ConfigDefault
from funart.commands.sequence_options import add_sequence_options, sequence_fields
from funart.outputs import add_output

log = logging.getLogger(__name__)

SEGMENTER_CHOICES = ("auto", "masks", "geometric")
"""--segmenter of ``funart map`` and ``funart run`` (funart.mapping.segment.SEGMENTER_CHOICES; kept here so
the CLI starts without importing the mapping stack)"""


def add_segmenter_option(p: argparse.ArgumentParser) -> None:
    """The --segmenter option shared by ``funart map`` and ``funart run`` (``funart demo`` gets it through run's options)."""
    p.add_argument(
        "--segmenter",
        choices=SEGMENTER_CHOICES,
        default="auto",
        help="instance labels: 'masks' fuses the sequence's 2D instance masks, 'geometric' segments the map in 3D, "
        "'auto' uses masks when the sequence has them, else geometric (default auto)",
    )


def _capture(name: str) -> ConfigDefault:
    return ConfigDefault("funart.capture.virtual:CaptureConfig", name)


def _tsdf(name: str) -> ConfigDefault:
    return ConfigDefault("funart.mapping.tsdf:TSDFConfig", name)


def _configure_capture(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", type=existing_path, metavar="SCENE_DIR", help="scene folder written by save_scene (scene_graph.json)")
    add_output(p, "--out", required=True, metavar="SEQ_DIR", help="output RGB-D sequence folder (written atomically; see --overwrite)")
    p.add_argument("--frames", type=positive_int, default=_capture("frames"), help="number of frames (default %(default)s)")
    p.add_argument("--width", type=positive_int, default=_capture("width"), help="image width in pixels (default %(default)s)")
    p.add_argument("--height", type=positive_int, default=_capture("height"), help="image height in pixels (default %(default)s)")
    p.add_argument("--fov", type=float, default=_capture("horizontal_fov_deg"), help="horizontal field of view in degrees (default %(default)s)")
    p.add_argument("--seed", type=int, default=_capture("seed"), help="seed of the trajectory and the noise (default %(default)s)")
    p.add_argument(
        "--noise",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="depth-sensor noise and pose jitter (default on; --no-noise renders clean depth and exact poses)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


@command("capture", "Render a virtual handheld RGB-D capture (depth, colour, poses, GT instance masks) of a scene.", _configure_capture)
def run_capture(args: argparse.Namespace) -> int:
    from funart.capture import CaptureConfig, DepthNoiseConfig, capture_to_disk
    from funart.scene import load_scene

    scene = load_scene(args.scene)
    cfg = CaptureConfig(
        frames=args.frames,
        width=args.width,
        height=args.height,
        horizontal_fov_deg=args.fov,
        seed=args.seed,
        noise=DepthNoiseConfig() if args.noise else None,
    )
    out = capture_to_disk(scene, args.out, cfg, progress=not args.quiet)
    print(f"wrote {cfg.frames} frames ({cfg.width} x {cfg.height}) of scene {scene.name!r} to {out}")
    return 0


def _configure_map(p: argparse.ArgumentParser) -> None:
    p.add_argument("sequence", type=existing_path, metavar="SEQ_DIR", help="RGB-D sequence folder (FunArt, ScanNet, ScanNet++, TUM or Replica layout)")
    add_output(p, "--out", required=True, metavar="MAP_DIR", help="output map folder (written atomically; see --overwrite)")
    p.add_argument("--voxel-size", type=positive_float, default=_tsdf("voxel_size_m"), help="TSDF voxel size in metres (default %(default)s)")
    p.add_argument("--truncation-voxels", type=positive_float, default=_tsdf("truncation_voxels"),
                   help="truncation distance in voxels (default %(default)s)")
    p.add_argument("--max-depth", type=positive_float, default=_tsdf("max_depth_m"), help="ignore depth beyond this many metres (default %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_segmenter_option(p)
    add_sequence_options(p)


@command("map", "Fuse an RGB-D sequence into an instance-labelled TSDF and extract its objects.", _configure_map)
def run_map(args: argparse.Namespace) -> int:
    from funart.datasets.rgbd import SequenceOptions, read_sequence
    from funart.datasets.rgbd.plausibility import require_plausible
    from funart.fsio import npz_bytes
    from funart.mapping import TSDFConfig, build_map, extract_objects, make_segmenter, save_map
    from funart.progress import sequence_progress

    seq = read_sequence(args.sequence, SequenceOptions(**sequence_fields(args)))
    require_plausible(seq, args.force)
    segmenter = make_segmenter(args.segmenter, has_masks=seq.has_instance, source=str(args.sequence))
    config = TSDFConfig(voxel_size_m=args.voxel_size, truncation_voxels=args.truncation_voxels, max_depth_m=args.max_depth)
    with sequence_progress(seq, "integrate", enabled=not args.quiet) as frames:
        tsdf, stats = build_map(frames, segmenter, config)
    objects = extract_objects(tsdf)
    summary = {
        "objects": [o.to_dict() for o in objects],
        "stats": {
            "frames": stats.frames,
            "integrate_s_per_frame": stats.integrate_s / max(stats.frames, 1),
            "segment_s": stats.segment_s,
            "annotate_s": stats.annotate_s,
            "blocks": tsdf.n_blocks,
            "observed_voxels": tsdf.n_voxels_observed,
        },
    }
    points = {f"instance_{o.instance_id}": o.points_world.astype("float32") for o in objects}
    save_map(
        tsdf,
        args.out,
        extra_files={"objects.json": (json.dumps(summary, indent=1) + "\n").encode(), "objects.npz": npz_bytes(points)},
    )
    print(f"map of {len(seq)} frames ({segmenter.name} segmenter): {len(objects)} objects, {tsdf.n_blocks} blocks -> {args.out}")
    for o in objects:
        name = f" ({o.gt_name})" if o.gt_name else ""
        print(f"  instance {o.instance_id}{name}: {len(o.points_world)} points, seen in {o.frames_seen} frames")
    return 0
