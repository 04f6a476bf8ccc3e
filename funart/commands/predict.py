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
import logging
from pathlib import Path

from funart.cli import command, existing_path
from funart.errors import InputError, ModelError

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
    p.add_argument("--out", type=Path, required=True, metavar="OUT", help="output folder (replaced atomically)")
    p.add_argument("--weights", type=Path, default=None, metavar="PATH", help="predictor weights (.safetensors; default assets/predictor/<preset>.safetensors)")
    p.add_argument("--preset", default="cpu", help="model preset the weights were trained with: paper, cpu or tiny (default cpu)")
    p.add_argument("--device", default="auto", help="auto (CUDA if available), cpu, cuda or cuda:N (default auto)")
    p.add_argument("--backbone", default="native", metavar="SPEC", help="'native' (assets/native_scvae) or a folder of SC-VAE checkpoints (default native)")
    p.add_argument("--resolution", type=int, default=None, metavar="R",
                   help=f"O-Voxel resolution (default {MESH_RESOLUTION} for objects with meshes, where the geometric rules find far more "
                   f"than at {NATIVE_RESOLUTION}; {NATIVE_RESOLUTION}, the native backbone's training resolution, for scene maps and "
                   "with --decoder-only; the paper uses 512)")
    p.add_argument("--decoder-only", action="store_true",
                   help="use the learned decoder's parts alone (default: merged with the geometric rules' parts, funart.model.ensemble)")
    p.add_argument("--min-score", type=float, default=None, metavar="S", help="discard queries with p(class) x IoU estimate below S (default 0.25)")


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
    import dataclasses

    from funart.model.config import get_preset

    cfg = get_preset(args.preset)  # ConfigError for an unknown preset, before anything heavy
    kind, inputs = _classify_input(args.input)
    weights = args.weights or default_weights(cfg.name)
    if not Path(weights).is_file():
        raise ModelError(
            f"predictor weights {weights} not found: no trained weights for preset {cfg.name!r} are installed; "
            "train them (funart.train.loop.Trainer, see funart/train) and pass --weights PATH"
        )
    from funart.model.inference import InferenceConfig, PartPredictor

    inference = InferenceConfig() if args.min_score is None else dataclasses.replace(InferenceConfig(), min_score=args.min_score)
    predictor = PartPredictor.from_weights(weights, preset=cfg.name, device=args.device, config=inference)
    try:
        from funart.backbone import FeatureExtractor, load_backbone
    except ImportError as exc:
        raise ModelError(f"the backbone module is not available in this installation ({exc}); predict needs funart.backbone") from None
    backbone = load_backbone(args.backbone, device=args.device)
    if backbone.f0_channels != cfg.f0_dim or backbone.latent_channels != cfg.z_dim:
        raise ModelError(
            f"backbone {args.backbone!r} gives {backbone.f0_channels} F0 / {backbone.latent_channels} Z channels, "
            f"preset {cfg.name!r} expects {cfg.f0_dim} / {cfg.z_dim}"
        )
    extractor = FeatureExtractor(backbone)

    from funart.model.ensemble import MergeConfig
    from funart.model.pipeline import predict_map, predict_scene
    from funart.prediction_folder import write_prediction
    from funart.scene import load_scene

    merge = None if args.decoder_only else MergeConfig()
    resolution = default_resolution(kind, args.decoder_only) if args.resolution is None else args.resolution
    total = 0
    for folder in inputs:
        out = args.out if kind != "folders" else args.out / folder.name
        if kind == "map":
            try:
                import funart.mapping  # noqa: F401
            except ImportError as exc:
                raise ModelError(f"{folder}: reading a scene map needs funart.mapping, which is not available ({exc})") from None
            graph, preds = predict_map(predictor, extractor, folder, resolution, name="scene", merge=merge)
        else:
            graph, preds = predict_scene(predictor, extractor, load_scene(folder), resolution, merge)
        write_prediction(out, graph, preds)
        n_parts = sum(len(o.parts) for o in graph.objects)
        n_fies = sum(len(o.all_fies) for o in graph.objects)
        total += len(graph.objects)
        print(f"{folder} -> {out}: {len(graph.objects)} objects, {n_parts} movable parts, {n_fies} FIEs")
    log.info("predicted %d objects", total)
    return 0
