"""``funart predict INPUT --out OUT``: movable parts, joints and FIEs of objects -> a predicted scene graph.

INPUT is one of
- a scene folder or its scene_graph.json (objects with meshes; one object or several),
- a folder of such scene folders (each predicted into OUT/<sub-folder name>/),
- a scene map folder (funart.mapping: map.json + voxels.npz).
Each output folder holds scene_graph.json (the prediction, see funart.scene.io) and
ovoxels/<object>.npz (the O-Voxel whose rows the predicted masks index), written atomically.
Needs trained predictor weights (--weights, default the shipped assets/predictor/<preset>.safetensors,
found through funart.assets_path) and a backbone (--backbone native = the shipped assets/native_scvae,
or a folder of official TRELLIS.2 checkpoints).
torch and the model are imported inside the handler.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
from pathlib import Path

from funart.cli import command, existing_path
from funart.cli_options import add_predictor_options, add_repair_option, config_default
from funart.errors import InputError, ModelError
from funart.outputs import add_output

log = logging.getLogger(__name__)


NATIVE_RESOLUTION = 64
MESH_RESOLUTION = 128
"""funart predict's default on objects with meshes, merged with the rules: FunArt-Synth val
GT-object AP50 59.5 against 53.2 at 64, pm-val 17.0 against 13.6 (benchmarks/RESULTS.md). On
scene maps (the TSDF route) 128 is worse (reconstructed val AP50 +axis 5.6 against 16.4), and
the decoder alone is trained at 64."""


def default_resolution(kind: str, decoder_only: bool) -> int:
    """The O-Voxel resolution ``funart predict`` uses when --resolution is not given."""
    return NATIVE_RESOLUTION if kind == "map" or decoder_only else MESH_RESOLUTION


def default_weights(preset: str) -> Path:
    """The shipped weights of ``preset``: predictor/<preset>.safetensors in the installed funart.assets or the checkout's assets/."""
    from funart.assets_path import asset_path

    return asset_path(f"predictor/{preset}.safetensors")


def _configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", type=existing_path, metavar="INPUT", help="a scene folder / scene_graph.json, a folder of them, or a scene map folder")
    add_output(p, "--out", required=True, metavar="OUT", help="output folder (written atomically; see --overwrite)")
    add_predictor_options(p, preset="cpu", resolution=None, min_score=None,
                          resolution_help=f"default {MESH_RESOLUTION} for objects with meshes, where the geometric rules find far more "
                          f"than at {NATIVE_RESOLUTION}; {NATIVE_RESOLUTION}, the native backbone's training resolution, for scene maps and "
                          "with --decoder-only",
                          min_score_help=f"default {config_default('min_score')}")
    p.add_argument("--decoder-only", action="store_true",
                   help="use the learned decoder's parts alone (default: merged with the geometric rules' parts, funart.model.ensemble)")
    add_repair_option(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _classify_input(path: Path) -> tuple[str, list[Path]]:
    """("scene", [folder]) | ("folders", [scene folders]) | ("map", [folder])."""
    if path.is_file():
        if path.name != "scene_graph.json":
            raise InputError(f"{path}: expected a scene_graph.json, a scene folder, a folder of scene folders or a scene map folder")
        return "scene", [path.parent]
    if (path / "scene_graph.json").is_file():
        return "scene", [path]
    if (path / "map.json").is_file():
        return "map", [path]
    subs = sorted(d for d in path.iterdir() if (d / "scene_graph.json").is_file())
    if not subs:
        raise InputError(f"{path}: no scene_graph.json, map.json or sub-folders with scene_graph.json found")
    return "folders", subs


@command("predict", "predict movable parts, joints and FIEs of objects (scene graphs or a scene map) with the trained part decoder", _configure)
def run(args: argparse.Namespace) -> int:
    from funart.model.config import get_preset
    from funart.pipeline.config import RunConfig

    cfg = get_preset(args.preset)  # ConfigError for an unknown preset, before anything heavy
    kind, inputs = _classify_input(args.input)
    resolution = default_resolution(kind, args.decoder_only) if args.resolution is None else args.resolution
    # the options as funart run checks them (device, resolution, score), before anything heavy
    RunConfig(device=args.device, backbone=args.backbone, weights=args.weights, preset=args.preset, resolution=resolution,
              min_score=config_default("min_score") if args.min_score is None else args.min_score, decoder_only=args.decoder_only)
    weights = args.weights or default_weights(cfg.name)
    if not Path(weights).is_file():
        raise ModelError(
            f"predictor weights {weights} not found: no trained weights for preset {cfg.name!r} are installed; "
            "train them (funart train, see funart/train) and pass --weights PATH"
        )
    if kind == "map":
        try:
            import funart.mapping  # noqa: F401
        except ImportError as exc:
            raise ModelError(f"{inputs[0]}: reading a scene map needs funart.mapping, which is not available ({exc})") from None
    from funart.fsio import atomic_output_dir
    from funart.pipeline.methods import DecoderMethod
    from funart.pipeline.predict import predict_map, predict_scene
    from funart.prediction_folder import write_prediction
    from funart.scene import load_scene

    method = DecoderMethod.load(weights, args.backbone, cfg.name, args.device, args.min_score, decoder_only=args.decoder_only)
    total = parts = 0
    with contextlib.ExitStack() as stack:
        # a folder of scenes is one output (one manifest): OUT/<scene>/ inside one atomic folder
        root = stack.enter_context(atomic_output_dir(args.out)) if kind == "folders" else None
        for folder in inputs:  # a progress bar per input, one step per object
            out = args.out if root is None else root / folder.name
            if kind == "map":
                graph, preds = predict_map(method, folder, resolution, name="scene", progress=not args.quiet)
            else:
                graph, preds = predict_scene(method, load_scene(folder), resolution, progress=not args.quiet)
            repaired = ""
            if args.repair:
                from funart.pipeline.verification import repair, repair_line

                repaired = ", " + repair_line(repair(preds, graph.room))
            write_prediction(out, graph, preds)
            n_parts = sum(len(o.parts) for o in graph.objects)
            n_fies = sum(len(o.all_fies) for o in graph.objects)
            total, parts = total + len(graph.objects), parts + n_parts
            shown = out if root is None else args.out / folder.name
            print(f"{folder} -> {shown}: {len(graph.objects)} objects, {n_parts} movable parts, {n_fies} FIEs{repaired}")
    log.info("predicted %d objects", total)
    return 0
