"""``funart export``: a scene folder -> convex collision parts -> URDF / MJCF / OpenUSD + a validation report.

Writes OUT_DIR/urdf/, OUT_DIR/mjcf/, OUT_DIR/usd/ (the requested formats) and
OUT_DIR/export_report.json (validators, cross-format agreement, collision method per body,
warnings), atomically: OUT_DIR appears complete or not at all. Exit code 0 when every body has
collision geometry, every validator passed and the formats agree, 1 when the files were written
but a check failed (see the report), 2 on an error.
Heavy modules (coacd, mujoco, pxr) are imported inside the handler.
"""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path

from funart.cli import command, existing_path, positive_float
from funart.errors import ConfigError
from funart.outputs import add_output

log = logging.getLogger(__name__)

DEFAULT_FORMATS = "urdf,mjcf,usd"


def default_cache_dir() -> Path:
    """$FUNART_CACHE/coacd, else $XDG_CACHE_HOME/funart/coacd, else ~/.cache/funart/coacd."""
    if os.environ.get("FUNART_CACHE"):
        return Path(os.environ["FUNART_CACHE"]) / "coacd"
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "funart" / "coacd"


def _formats(text: str) -> tuple[str, ...]:
    from funart.export import FORMATS

    names = tuple(dict.fromkeys(t.strip().lower() for t in text.split(",") if t.strip()))
    bad = [n for n in names if n not in FORMATS]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"unknown format(s) {bad or [text]}; choose from {','.join(FORMATS)}")
    return names


def _configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene_dir", type=existing_path, metavar="SCENE_DIR", help="a scene folder (scene_graph.json + meshes)")
    add_output(parser, "--out", required=True, metavar="OUT_DIR", help="output folder (written atomically; see --overwrite)")
    parser.add_argument("--formats", type=_formats, default=_formats(DEFAULT_FORMATS), help=f"comma-separated formats (default {DEFAULT_FORMATS})")
    parser.add_argument("--cache", type=Path, default=None, metavar="DIR", help="CoACD cache folder (default $FUNART_CACHE/coacd or ~/.cache/funart/coacd)")
    parser.add_argument("--no-cache", action="store_true", help="do not read or write the CoACD cache")
    parser.add_argument("--max-hulls", type=int, default=-1, metavar="N", help="cap on convex hulls per body (-1 = none, the default; a cap can fill cavities)")
    parser.add_argument("--threshold", type=positive_float, default=None, metavar="M", help="CoACD concavity threshold in metres (default 0.008)")
    parser.add_argument("--timeout", type=positive_float, default=None, metavar="S", help="safety limit in seconds per CoACD component before its fallback (default 600)")
    parser.add_argument("--fast", action="store_true", help="coarser, faster CoACD search (previews)")
    parser.add_argument("--no-room", action="store_true", help="leave the floor and walls out")
    parser.add_argument("--no-validate", action="store_true", help="skip the validators")
    parser.add_argument("--no-agreement", action="store_true", help="skip the cross-format agreement check")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


@command("export", "export a scene folder as URDF / MJCF / OpenUSD with CoACD collision hulls, validated", _configure)
def run_export(args: argparse.Namespace) -> int:
    import dataclasses
    import sys

    from funart.export.bundle import REPORT_FILE, export_scene
    from funart.export.collision import FAST_CONFIG, CollisionConfig, decompose_scene
    from funart.prediction_folder import prediction_voxels
    from funart.scene import load_scene

    scene_file = args.scene_dir / "scene_graph.json" if args.scene_dir.is_dir() else args.scene_dir
    scene = load_scene(scene_file.parent)
    if args.no_room:
        scene = dataclasses.replace(scene, room=None)
    config = FAST_CONFIG if args.fast else CollisionConfig()
    changes = {}
    if args.max_hulls != -1:
        changes["max_convex_hull"] = args.max_hulls
    if args.threshold is not None:
        changes["threshold"] = args.threshold
    if args.timeout is not None:
        changes["timeout_s"] = args.timeout
    try:
        config = dataclasses.replace(config, **changes)
    except TypeError as exc:
        raise ConfigError(f"export: bad CoACD settings {changes}: {exc}") from exc
    cache = None if args.no_cache else (args.cache or default_cache_dir())
    # a funart predict folder: mask-only parts get their geometry from the stored O-Voxels
    collision = decompose_scene(scene, config, cache_dir=cache, progress=not args.quiet, voxels=prediction_voxels(scene_file.parent, scene))
    report = export_scene(scene, collision, args.out, formats=args.formats, validate=not args.no_validate, agreement=not args.no_agreement,
                          progress=not args.quiet)
    n_hulls = sum(len(r.hulls) for _, r in collision.items())
    n_cached = sum(r.cached for _, r in collision.items())
    print(f"{scene.name}: {len(collision)} bodies, {n_hulls} hulls ({n_cached} bodies cached, {collision.seconds:.1f} s decomposition)", file=sys.stderr)
    if report.collision_missing:
        print(f"  collision: NO collision geometry for {', '.join(report.collision_missing)} (export not ok)", file=sys.stderr)
    for fmt in report.main_files:
        v = report.validation.get(fmt)
        status = "not validated" if v is None else ("valid" if v.ok else f"{len(v.issues)} issue(s)")
        print(f"  {fmt}: {args.out / report.main_files[fmt]} ({status})", file=sys.stderr)
    if report.agreement is not None:
        print(f"  agreement: {'ok' if report.agreement.ok else f'{len(report.agreement.disagreements)} disagreement(s)'}", file=sys.stderr)
    print(f"  report: {args.out / REPORT_FILE}", file=sys.stderr)
    return 0 if report.ok else 1
