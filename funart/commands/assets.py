"""``funart assets``: generate procedural objects / scenes, import PartNet-Mobility, render previews.

Every item becomes one scene folder (``scene_graph.json`` + meshes, see ``funart.scene.io``)
with a ``preview.png`` next to it, written atomically (the folder appears complete or not at all);
``import`` also writes ``OUT/import_report.json`` (every object's import report and a summary).
Heavy modules (the generator, the importer, the renderer) are imported inside the handlers.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TypeVar

from funart.cli import command, existing_path, positive_int
from funart.errors import ConfigError, InputError, listed
from funart.outputs import add_output

log = logging.getLogger(__name__)

T = TypeVar("T")
PREVIEW_FILE = "preview.png"


def _progress(items: Iterable[T], total: int, label: str, enabled: bool) -> Iterator[T]:
    """``items``, one step of funart.progress's bar each (drawn on a terminal unless --quiet)."""
    from funart.progress import progress_bar

    with progress_bar(total, label, enabled) as advance:
        for item in items:
            yield item
            advance(getattr(item, "name", str(item)))


def _configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="assets_command", metavar="ACTION")

    gen = sub.add_parser(
        "generate",
        help="generate procedural objects (--category) or scenes (--scenes)",
        description="Generate procedural assets with funart.procgen. Item i uses seed SEED + i; each item is "
        "written to OUT/<name>/ (scene_graph.json, meshes, preview.png).",
    )
    what = gen.add_mutually_exclusive_group(required=True)
    what.add_argument("--category", help="object category (see `funart assets list`)")
    what.add_argument("--scenes", type=positive_int, metavar="N", help="number of whole scenes to generate")
    gen.add_argument("--count", type=positive_int, default=1, help="number of objects (with --category; default 1)")
    gen.add_argument("--seed", type=int, default=0, help="seed of the first item (default 0)")
    add_output(gen, "--out", kind="collection", required=True, help="output folder (one sub-folder per item, each written atomically)")
    gen.add_argument("--no-preview", action="store_true", help="skip preview.png")
    gen.add_argument("--quiet", action="store_true", help="no progress bar or info lines")

    imp = sub.add_parser(
        "import",
        help="import PartNet-Mobility objects (one object folder or a root with INDEX.tsv) or your own URDF / MJCF / USD",
        description="Import PartNet-Mobility objects as metric, Z-up scene folders OUT/<name>/ "
        "(see funart.datasets.partnet_mobility for frames, scale and labels), or a plain URDF, MJCF or USD "
        "articulation as OUT/<name>/ with its collision geometry kept as given (see funart.twins).",
    )
    imp.add_argument("source", type=existing_path, metavar="SOURCE",
                     help="a PartNet-Mobility object folder (mobility.urdf) or root (INDEX.tsv), or a .urdf / MJCF .xml / .usd(a|c|z) file")
    add_output(imp, "--out", kind="collection", required=True, help="output folder (one sub-folder per object, each written atomically)")
    imp.add_argument("--ids", nargs="+", metavar="ID", help="only these object ids (with a root)")
    imp.add_argument("--no-preview", action="store_true", help="skip preview.png")
    imp.add_argument("--quiet", action="store_true", help="no progress bar or info lines")
    imp.add_argument("--package-dir", action="append", default=[], metavar="NAME=PATH", help="(URDF) where package://NAME/... or model://NAME/... meshes live; repeatable")
    imp.add_argument("--category", default="object", help="(URDF / MJCF / USD) the object category to record (default: object)")

    pre = sub.add_parser(
        "preview",
        help="render a scene folder to PNG",
        description="Render a scene folder: a single object at rest / half open / open (parts and jointed FIEs), or a "
        "whole scene with the walls between camera and room cut away.",
    )
    pre.add_argument("scene_dir", type=existing_path, metavar="SCENE_DIR", help="a folder with scene_graph.json")
    add_output(pre, "--out", kind="file", help=f"PNG to write (default SCENE_DIR/{PREVIEW_FILE}, replaced)")
    pre.add_argument("--width", type=positive_int, default=320, help="tile width in pixels (default 320)")
    pre.add_argument("--height", type=positive_int, default=240, help="tile height in pixels (default 240)")
    pre.add_argument("--views", nargs="+", default=["front_left"], help="object views (front, front_left, front_right, left, right, back, top)")
    pre.add_argument("--no-axes", action="store_true", help="do not draw joint axes")

    sub.add_parser("list", help="print the asset categories", description="Print the procedural categories and the importable PartNet-Mobility categories.")
    parser.set_defaults(_assets_parser=parser)


def _write_item(folder: Path, scene, preview: bool) -> float:
    """Write one scene folder atomically with its preview; returns the render time in seconds."""
    from funart.fsio import atomic_output_dir
    from funart.render import render_object_states, render_scene, save_png
    from funart.scene import write_scene

    render_s = 0.0
    with atomic_output_dir(folder) as tmp:
        write_scene(scene, tmp)
        if preview:
            t0 = time.perf_counter()
            if len(scene.objects) == 1 and scene.room is None:
                img = render_object_states(_with_fie_bodies(scene.objects[0]), title=scene.objects[0].name)
            else:
                img = render_scene(scene)
            save_png(tmp / PREVIEW_FILE, img)
            render_s = time.perf_counter() - t0
    return render_s


def _with_fie_bodies(obj):
    """The object with its jointed FIEs as bodies, so previews show knobs turn and rockers tilt."""
    from funart.scene.bodies import fie_bodies_as_parts

    return fie_bodies_as_parts(obj)


def _procgen():
    try:
        import funart.procgen as procgen
    except ImportError as exc:
        raise ConfigError(f"the procedural generator funart.procgen is not available: {exc}") from exc
    return procgen


def _generate(args: argparse.Namespace) -> int:
    from funart.scene import sanitize_name, single_object_scene

    procgen = _procgen()
    out: Path = args.out
    written = 0
    if args.category is not None:
        if args.category not in procgen.CATEGORIES:
            raise ConfigError(f"--category: unknown category {args.category!r}, expected one of {listed(sorted(procgen.CATEGORIES))}")
        for i in _progress(range(args.count), args.count, f"generate {args.category}", not args.quiet):
            seed = args.seed + i
            obj = procgen.generate_object(args.category, seed, name=sanitize_name(f"{args.category}_{seed:05d}"))
            _write_item(out / obj.name, single_object_scene(obj), not args.no_preview)
            written += 1
    else:
        if not hasattr(procgen, "generate_scene"):
            raise ConfigError("--scenes: this version of funart.procgen has no generate_scene")
        for i in _progress(range(args.scenes), args.scenes, "generate scenes", not args.quiet):
            scene = procgen.generate_scene(args.seed + i)
            _write_item(out / scene.name, scene, not args.no_preview)
            written += 1
    print(f"wrote {written} item(s) to {out}")
    return 0


def _import(args: argparse.Namespace) -> int:
    from funart.datasets.partnet_mobility import (
        INDEX_FILE,
        REPORT_KEY,
        URDF_FILE,
        iter_partnet_mobility,
        load_partnet_mobility,
        read_index,
        summarise,
    )
    from funart.fsio import atomic_write_text
    from funart.scene import single_object_scene

    src: Path = args.source
    if src.is_file():
        from funart.commands.twin_check import import_twin

        if args.ids:
            raise InputError(f"--ids: {src} is a single file, not a PartNet-Mobility root with {INDEX_FILE}")
        import_twin(src, args.out, args.package_dir, args.category, not args.no_preview)
        return 0
    if (src / URDF_FILE).is_file():
        if args.ids:
            raise InputError(f"--ids: {src} is a single object folder, not a root with {INDEX_FILE}")
        objects: Iterable = [load_partnet_mobility(src)]
        total = 1
    elif (src / INDEX_FILE).is_file():
        total = len(args.ids) if args.ids else len(read_index(src))
        objects = iter_partnet_mobility(src, ids=args.ids)
    else:
        raise InputError(f"{src}: neither an object folder ({URDF_FILE}) nor a root ({INDEX_FILE}) of PartNet-Mobility; "
                         "a URDF / MJCF / USD file of your own is given as the file itself")
    n, t0, render_s, reports = 0, time.perf_counter(), 0.0, []
    for obj in _progress(objects, total, "import", not args.quiet):
        render_s += _write_item(args.out / obj.name, single_object_scene(obj), not args.no_preview)
        reports.append(obj.extras[REPORT_KEY])
        n += 1
        log.debug("%s: %s (%s), %d parts, %d FIEs, %.3f m/unit", obj.name, obj.source.get("id"), obj.category, len(obj.parts), len(obj.all_fies), obj.source["scale_m_per_unit"])
    summary = summarise(reports)
    atomic_write_text(args.out / "import_report.json", json.dumps({"summary": summary, "objects": reports}, indent=1))
    print(f"imported {n} object(s) to {args.out} in {time.perf_counter() - t0:.1f} s (previews {render_s:.1f} s): "
          f"{summary['parts']} movable parts, {summary['jointed_fies']} jointed FIEs, {summary['void']} void parts")
    if summary["missing_files"]:
        print("annotation files absent (labels from the category and joint types; notes in import_report.json): "
              + ", ".join(f"missing {k}: {v}" for k, v in summary["missing_files"].items()))
    return 0


def _preview(args: argparse.Namespace) -> int:
    from funart.render import render_object_states, render_scene, save_png
    from funart.scene import load_scene

    scene = load_scene(args.scene_dir)
    out = args.out or (args.scene_dir / PREVIEW_FILE)
    if len(scene.objects) == 1 and scene.room is None:
        img = render_object_states(
            _with_fie_bodies(scene.objects[0]), views=tuple(args.views), width=args.width, height=args.height, draw_axes=not args.no_axes,
            title=scene.objects[0].name,
        )
    else:
        img = render_scene(scene, width=args.width, height=args.height, draw_axes=not args.no_axes)
    save_png(out, img)
    print(f"wrote {out} ({img.shape[1]}x{img.shape[0]})")
    return 0


def _list(args: argparse.Namespace) -> int:
    from funart.datasets.partnet_mobility import SIZE_TABLE

    try:
        procgen = _procgen()
        print("procedural (funart assets generate --category):")
        for name in sorted(procgen.CATEGORIES):
            print(f"  {name}")
    except ConfigError as exc:
        print(f"procedural: unavailable ({exc})", file=sys.stderr)
    print("partnet-mobility (funart assets import), category[/source folder]: metric size")
    for key, size in SIZE_TABLE.items():
        print(f"  {key}: {size.dimension} {size.size_m} m ({size.note})")
    return 0


_ACTIONS = {"generate": _generate, "import": _import, "preview": _preview, "list": _list}


@command("assets", "generate, import and preview assets (objects and scenes)", _configure)
def run(args: argparse.Namespace) -> int:
    action = getattr(args, "assets_command", None)
    if action is None:
        args._assets_parser.print_help()
        return 1
    return _ACTIONS[action](args)
