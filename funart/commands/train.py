"""``funart train ...``: the staged training of the part predictor from a recipe, and the fusion fit.

    funart train specs    --recipe cpu_v4              # objects per split the recipe makes
    funart train prepare  --recipe cpu_v4 --shard 0/2  # GT objects -> O-Voxel + labels + instances
    funart train features --recipe cpu_v4             # backbone features + token selection
    funart train recon    --recipe cpu_v4 --scenes 0:4 # reconstructed examples (funart run's stages)
    funart train fit      --recipe cpu_v4 --stage stage1   # one stage (resumable); --all: every stage
    funart train eval     --recipe cpu_v4 --weights W  # Articulate3D protocol on the validation splits
    funart train coverage --recipe cpu_v4              # FIE token coverage of the token selection
    funart train export   --recipe cpu_v4 --run stage5 --weights assets/predictor/cpu.safetensors
    funart train summary  --recipe cpu_v4 --run stage5 # training.json + curves.png
    funart train fusion   [--predictions]              # refit sim_check/fusion.json

A recipe (``funart.train.recipe``; shipped ones in funart/train/recipes/) names the data sources
with their splits and the stages; every intermediate lives in the work folder (``--work``,
default the recipe's), so each step resumes. torch is imported inside the handlers.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from funart.cli import command
from funart.outputs import add_output

STEPS = ("specs", "prepare", "features", "recon", "fit", "eval", "coverage", "export", "summary", "fusion")


def _recipe_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--recipe", default="cpu_v4", help="a recipe TOML file or the name of a shipped one (default cpu_v4: the shipped weights')")
    add_output(p, "--work", kind="work", default=None, help="work folder (default: the recipe's data.work)")


def _overrides(items: list[str], option: str) -> dict:
    """``FIELD=VALUE`` strings -> {field: value}, VALUE read as JSON where it parses (0.1, false)."""
    import json

    from funart.errors import ConfigError

    fields = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"{option} {item!r}: expected FIELD=VALUE")
        try:
            fields[key] = json.loads(value)
        except json.JSONDecodeError:
            fields[key] = value
    return fields


def _configure(p: argparse.ArgumentParser) -> None:
    from funart.cli_options import add_predictor_options

    sub = p.add_subparsers(dest="step", metavar="STEP", required=True)
    s = sub.add_parser("specs", help="print how many objects per split the recipe makes")
    _recipe_options(s)
    for name, text in (("prepare", "GT objects -> O-Voxel + labels + instance targets (resumable)"),
                       ("features", "backbone features + token selection of the prepared objects (resumable)")):
        s = sub.add_parser(name, help=text)
        _recipe_options(s)
        s.add_argument("--shard", default="0/1", help="I/N: every N-th spec from the I-th (parallel workers)")
        s.add_argument("--quiet", action="store_true", help="no progress bar or info lines")
        if name == "features":
            s.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                           help="ModelConfig field over the preset (e.g. num_surface_tokens=2048 caches larger selections)")
    s = sub.add_parser("recon", help="reconstructed training examples of composed scenes (resumable by scene)")
    _recipe_options(s)
    s.add_argument("--scenes", default=None, help="funart-synth-train scene seeds A:B (default: the recipe's reconstructed source)")
    s.add_argument("--smoke", action="store_true", help="one scene of 1 object, 12 frames of 160 x 120")
    s.add_argument("--keep-cache", action="store_true", help="keep the per-scene capture / map cache under <work>/recon/cache")
    s.add_argument("--until", default=None, metavar="HH:MM", help="start no scene after this UTC wall-clock time (today)")
    s.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    s.add_argument("--quiet", action="store_true", help="no progress bar or info lines")
    s = sub.add_parser("fit", help="train one stage of the recipe (resumable), or every stage in order")
    _recipe_options(s)
    g = s.add_mutually_exclusive_group(required=True)
    g.add_argument("--stage", help="the stage's name (its run folder under the work folder)")
    g.add_argument("--all", action="store_true", help="every stage in order")
    s.add_argument("--init-from", type=Path, default=None, help="warm-start from this checkpoint / weights instead of the stage's init_from")
    s.add_argument("--quiet", action="store_true", help="no progress bar or info lines")
    s = sub.add_parser("eval", help="the predictor on the recipe's validation splits (GT-object setting)")
    _recipe_options(s)
    add_predictor_options(s, weights=str(Path("assets/predictor/cpu.safetensors")), min_score=0.05, only=("backbone", "weights", "min_score"))
    s.add_argument("--infer-tokens", type=int, default=None, help="surface tokens at inference (default: the preset's N)")
    s.add_argument("--eval-resolution", type=int, default=None, metavar="R", help="voxelise each GT object at R (default: the prepared O-Voxels)")
    s.add_argument("--merge-geometric", action="store_true", help="merge the geometric rules' parts with the decoder's (funart predict's default)")
    s.add_argument("--mask-threshold", type=float, default=0.5, help="InferenceConfig.mask_threshold")
    s.add_argument("--none-class", choices=("discard", "rank"), default="discard", help="InferenceConfig.none_class")
    s.add_argument("--quiet", action="store_true", help="no progress bar or info lines")
    add_output(s, "--out", kind="file", default=None, help="results JSON (default <work>/eval.json)")
    s = sub.add_parser("coverage", help="FIE token coverage of farthest-point sampling")
    _recipe_options(s)
    s.add_argument("--n", type=int, nargs="+", default=[1024, 1536, 2048, 4096])
    s.add_argument("--limit", type=int, default=19)
    add_output(s, "--out", kind="file", default=None, help="results JSON (default <work>/coverage.json)")
    s = sub.add_parser("export", help="a run's weights -> a shipped (fp16) weights file")
    _recipe_options(s)
    s.add_argument("--run", default=None, help="the stage whose weights to export (default: the last stage)")
    s.add_argument("--src", type=Path, default=None, help="the trained fp32 weights (default <work>/<run>/model.safetensors)")
    add_output(s, "--weights", kind="file", required=True, help="the weights file to write")
    s = sub.add_parser("summary", help="training.json + curves.png of a run (default into assets/predictor)")
    _recipe_options(s)
    s.add_argument("--run", default=None, help="the stage (default: the last stage)")
    s.add_argument("--dst", type=Path, default=Path("assets/predictor"), help="folder to write to (default assets/predictor)")
    from funart.train.fusion import configure as configure_fusion

    s = sub.add_parser("fusion", help="refit the predictor/simulation score fusion (sim_check/fusion.json)",
                       description="Refit the fusion coefficients; see funart.train.fusion.")
    configure_fusion(s)


@command("train", "Train the part predictor from a recipe (prepare, features, recon, fit, eval, ...) and refit the score fusion", _configure)
def run(args: argparse.Namespace) -> int:
    import logging

    if not getattr(args, "quiet", False):
        logging.getLogger().setLevel(logging.INFO)
    if args.step == "fusion":
        from funart.train.fusion import run as run_fusion

        return run_fusion(args)
    from funart.train.recipe import load_recipe

    recipe = load_recipe(args.recipe, args.work)
    work = recipe.work
    if args.step == "specs":
        specs = recipe.specs()
        for split in ["train", *recipe.val_splits]:
            print(split, sum(s.split == split for s in specs))
        return 0
    if args.step == "prepare":
        from funart.train.prepare import prepare

        prepare(recipe, work, args.shard, progress=not args.quiet)
        return 0
    if args.step == "features":
        from funart.train.prepare import features

        features(recipe, work, args.shard, _overrides(args.set, "--set"), progress=not args.quiet)
        return 0
    if args.step == "recon":
        import torch

        from funart.train.recon import build, parse_scenes, recon_config

        torch.set_num_threads(args.threads)
        src = recipe.reconstructed()
        if args.scenes is not None:
            seeds = list(parse_scenes(args.scenes))
        elif src is not None:
            seeds = src.scenes
        else:
            from funart.errors import ConfigError

            raise ConfigError(f"{recipe.path}: no reconstructed source; pass --scenes A:B")
        build(work, recon_config(recipe, args.smoke), seeds[:1] if args.smoke else seeds, keep_cache=args.keep_cache, until=args.until, progress=not args.quiet)
        return 0
    if args.step == "fit":
        from funart.train.fit import fit_stage

        for stage in recipe.stages if args.all else [recipe.stage(args.stage)]:
            result = fit_stage(recipe, stage.name, work, init_from=args.init_from, progress=not args.quiet)
            last = result.history[-1] if result.history else {}
            print(f"{work / stage.name}: epochs {result.start_epoch}..{len(result.history) - 1}, "
                  f"last train {last.get('train_total')}, val {last.get('val_total')}")
        return 0
    if args.step == "eval":
        from funart.train.evaluate import evaluate_weights

        evaluate_weights(recipe, work, Path(args.weights), args.out or work / "eval.json", backbone=args.backbone, min_score=args.min_score,
                         infer_tokens=args.infer_tokens, eval_resolution=args.eval_resolution, merge_geometric=args.merge_geometric,
                         mask_threshold=args.mask_threshold, none_class=args.none_class, progress=not args.quiet)
        return 0
    if args.step == "coverage":
        from funart.train.evaluate import coverage

        coverage(recipe, work, args.out or work / "coverage.json", args.n, args.limit)
        return 0
    run_name = args.run or (recipe.stages[-1].name if recipe.stages else None)
    if run_name is None:
        from funart.errors import ConfigError

        raise ConfigError(f"{recipe.path}: no stages; pass --run")
    if args.step == "export":
        from funart.train.ship import export_run

        print(export_run(recipe, args.src or work / run_name / "model.safetensors", args.weights))
        return 0
    from funart.train.ship import summary

    out = summary(recipe, work, run_name, args.dst)
    print({k: v for k, v in out.items() if k not in ("history", "config", "backbone", "data")})
    return 0
