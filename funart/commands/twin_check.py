"""``funart check`` / ``funart plan`` / ``funart assets import`` on a user's own twin.

A twin is a URDF, an MJCF, a USD articulation or a scene folder written by ``funart assets
import`` (``funart.twins``). It is checked with its own collision geometry as given (with
``--redecompose``: FunArt's CoACD decomposition of its visual meshes). Output of ``check``:
the usual report.json / summary.md / pictures, plus twin.json (defects, named warnings, the
convexity of every collision mesh, the worst penetration per joint and partner). Exit codes:
0 no defect, 1 a defect of the model (or a joint below ``--fail-below``), 2 bad input.
This module registers no command; ``funart.commands.check`` and ``assets`` call it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_twin_options(p: argparse.ArgumentParser) -> None:
    """Options that only matter when the input is a twin."""
    g = p.add_argument_group("your own twin (a .urdf, MJCF .xml, .usd/.usda/.usdc/.usdz, or a folder from funart assets import)")
    g.add_argument("--package-dir", action="append", default=[], metavar="NAME=PATH",
                   help="where package://NAME/... (or Gazebo model://NAME/...) meshes live (repeatable; else a package.xml above the URDF or ROS_PACKAGE_PATH)")
    g.add_argument("--redecompose", action="store_true",
                   help="collide FunArt's CoACD decomposition of the visual meshes instead of the twin's own collision geometry")
    g.add_argument("--concavity-mm", type=float, default=None, metavar="MM",
                   help="a collision mesh whose convex hull fills a cavity deeper than this is not convex (default 8 mm, FunArt's CoACD threshold)")


def refuse_twin_options(args: argparse.Namespace) -> None:
    """ConfigError when a twin-only option is given with a FunArt scene (it would do nothing)."""
    given = [flag for flag, on in (("--package-dir", args.package_dir), ("--redecompose", args.redecompose),
                                   ("--concavity-mm", args.concavity_mm is not None)) if on]
    if given:
        from funart.errors import ConfigError

        raise ConfigError(f"{' '.join(given)}: only for your own twin (a .urdf, MJCF .xml, .usd or a folder from funart assets import), "
                          f"not for the scene graph {args.scene_dir}")


def is_twin(path: Path) -> bool:
    from funart.twins import twin_format

    return twin_format(path) is not None


def load(args: argparse.Namespace):
    from funart.twins import load_twin
    from funart.twins.paths import parse_package_dirs

    return load_twin(args.scene_dir, parse_package_dirs(args.package_dir), cache_dir=getattr(args, "cache", None))


def _config(args: argparse.Namespace, sweep=None):
    from dataclasses import replace

    from funart.export.collision import FAST_CONFIG, CollisionConfig
    from funart.sim_check.runner import CheckConfig
    from funart.twins.check import TwinCheckConfig

    check = CheckConfig(include_room=False) if sweep is None else CheckConfig(sweep=sweep, include_room=False)
    cfg = TwinCheckConfig(check=check, redecompose=args.redecompose, collision=FAST_CONFIG if args.fast_collision else CollisionConfig())
    if args.concavity_mm is not None:
        if not args.concavity_mm > 0:
            from funart.errors import ConfigError

            raise ConfigError(f"--concavity-mm: expected a positive number of millimetres, got {args.concavity_mm}")
        cfg = replace(cfg, concavity_threshold_m=args.concavity_mm / 1000.0)
    return cfg


def run_twin_check(args: argparse.Namespace, sweep, obstacles: tuple) -> int:
    """``funart check TWIN --out OUT``: report files, printed defects / warnings, exit code."""
    from funart.fsio import atomic_output_dir, atomic_write_text
    from funart.sim_check.report import write_report
    from funart.twins.check import check_twin, twin_markdown

    refused = [flag for flag, on in (("--write-scene", args.write_scene), ("--clip-ranges", args.clip_ranges), ("--resolve-direction", args.resolve_direction),
                                     ("--score-ground-truth", args.score_ground_truth), ("--fusion", args.fusion is not None)) if on]
    if refused:
        from funart.errors import ConfigError

        raise ConfigError(f"{' '.join(refused)}: not for a twin, which is checked as given (its joints are no predictions); "
                          "funart assets import makes it a scene folder")
    from funart.commands.check import checked_motions

    twin = load(args)
    checked_motions(twin.scene, args.plan, twin.part_name)  # before the sweeps
    tr = check_twin(twin, _config(args, sweep), obstacles=obstacles, cache_dir=args.cache, progress=not args.quiet)
    plans = []
    with atomic_output_dir(args.out) as tmp:
        if args.swept_volumes:
            from funart.sim_check.plan import swept_volume
            from funart.sim_check.runner import model_interval

            for js in tr.report.joints:
                sv = swept_volume(tr.sim, js.object, js.part, *model_interval(tr.sim, twin.scene, js))
                (tmp / "swept").mkdir(exist_ok=True)
                sv.mesh.export(tmp / "swept" / f"{js.object}__{js.part}.stl")
        write_report(tr.report, twin.scene, tmp, pictures=not args.no_pictures, extra_markdown=twin_markdown(tr))
        atomic_write_text(tmp / "twin.json", json.dumps(tr.to_dict(), indent=1, allow_nan=False, default=float) + "\n")
        for text in args.plan:
            plans.append(_motion(tr.sim, twin, text, sweep.penetration_tol_m))
        if plans:
            atomic_write_text(tmp / "plans.json", json.dumps(plans, indent=1) + "\n")
    joints, elements = tr.report.joints, tr.report.fie_joints
    swept = f"{len(joints) + len(elements)} joints ({len(joints)} of parts, {len(elements)} of jointed elements)" if elements else f"{len(joints)} joints"
    print(f"{twin.path}: {swept} swept on {'FunArt-decomposed' if tr.redecomposed else 'its own'} collision geometry, "
          f"{len(tr.defects)} defect(s), {len(tr.warnings)} warning(s); report in {args.out}")
    for d in tr.defects:
        print(f"  defect: {d.message()}")
    _print_warnings(tr.warnings)
    for key, why in twin.not_checked.items():
        print(f"  not checked: {key} (joint {twin.joints.get(key)!r}): {why}")
    for row in tr.joint_rows():
        worst = max(row["partners"], key=lambda p: p["max_penetration_m"], default=None)
        pen = "no penetration" if worst is None else f"worst penetration {1000 * worst['max_penetration_m']:.1f} mm with {worst['link']!r}"
        print(f"  {row['source_joint'] or row['joint']}: confidence {row['confidence']:.3f}, {pen}{', flags ' + ', '.join(row['flags']) if row['flags'] else ''}")
    for r in plans:
        print(f"  plan {r['object']}/{r['part']} -> {r['target']:.4g}: {'free' if r['free'] else 'BLOCKED'}")
        if r.get("note"):
            print(f"    note: {r['note']}")
    return _verdict(tr, args.fail_below)


def _verdict(tr, fail_below: float | None) -> int:
    """The exit code of a twin check, as for FunArt's own scenes (``funart.exit_codes``), with the
    result line: a defect of the model or a flagged joint is FLAGGED, no movable joint EMPTY. The
    joints are the parts' and the jointed elements', as in ``funart.pipeline.report.verdict``."""
    from funart import exit_codes

    joints = [*tr.report.joints, *tr.report.fie_joints]
    flagged = [j for j in joints if j.flags]
    if not joints:
        print("result: EMPTY RESULT: the twin has no movable joint to sweep" + (f" ({len(tr.defects)} defect(s))" if tr.defects else ""))
    else:
        print(f"result: {'NOT VERIFIED' if flagged or tr.defects else 'VERIFIED'}: {len(joints) - len(flagged)} of {len(joints)} joints verified, "
              f"{len(flagged)} flagged, {len(tr.defects)} defect(s) of the model")
    if fail_below is not None and any((j.confidence or 0.0) < fail_below for j in joints):
        return exit_codes.NO
    if tr.defects or flagged:
        return exit_codes.FLAGGED
    return exit_codes.EMPTY if not joints else exit_codes.OK


def _motion(sim, twin, text: str, tol_m: float) -> dict:
    """A plan query OBJ/PART=VALUE on a twin; PART may be the part, its source link or joint. A
    motion that starts in penetration deeper than ``tol_m`` gets a ``note``."""
    from funart.errors import SimCheckError
    from funart.sim_check.plan import check_scene_motion
    from funart.sim_check.plan_cli import parse_motion

    obj, part, value = parse_motion(text)
    try:
        part = twin.part_name(obj, part)
    except KeyError as exc:
        raise SimCheckError(f"motion {text}: {exc.args[0]}") from None
    r = check_scene_motion(sim, twin.scene, obj, part, value).to_dict()
    start = r["samples"]["min_distance"][0]
    if start is not None and start < -tol_m:  # motions are judged beyond the start overlap: say so
        r["note"] = (f"at the start {obj}/{part} already penetrates its surroundings by {-1000 * start:.1f} mm (collision geometry that "
                     "overlaps at rest, e.g. the hull of a non-convex mesh); the answer counts only penetration beyond that: "
                     "funart check names the defect")
    return r


def twin_plans(args: argparse.Namespace, obstacles: tuple) -> list[dict]:
    """``funart plan TWIN OBJ/PART=VALUE...``: the answers (scene-graph joint units)."""
    from funart.twins.check import build_twin_sim, twin_collision

    from funart.commands.check import checked_motions

    twin = load(args)
    checked_motions(twin.scene, args.motion, twin.part_name)  # before the collision model is built
    cfg = _config(args)
    sim = build_twin_sim(twin, twin_collision(twin, cfg, args.cache, not args.quiet), cfg.check, obstacles, as_given=not cfg.redecompose)
    return [_motion(sim, twin, text, cfg.check.sweep.penetration_tol_m) for text in args.motion]


def import_twin(source: Path, out: Path, package_dirs: list[str], category: str, preview: bool) -> Path:
    """``funart assets import FILE --out OUT``: OUT/<name>/ with the source collision kept."""
    from funart.twins import load_twin
    from funart.twins.check import measure_convexity
    from funart.twins.folder import write_twin
    from funart.twins.model import TwinWarning
    from funart.twins.paths import parse_package_dirs

    twin = load_twin(source, parse_package_dirs(package_dirs), category=category)
    convex = measure_convexity(twin, _default_threshold())
    notes = []
    for g, c in convex.items():
        if c.nonconvex:
            src = twin.geometry[g]
            notes.append(TwinWarning("nonconvex_collision", f"link {src.link!r} collision mesh {src.label!r}",
                                             f"not convex (cavity {1000 * c.concavity_m:.0f} mm deep): MuJoCo collides its convex hull; "
                                             "funart check tells whether it swallows another body"))

    def add_preview(tmp: Path) -> None:
        from funart.render import render_object_states, render_scene, save_png

        scene = twin.scene
        img = render_object_states(scene.objects[0], title=scene.objects[0].name) if len(scene.objects) == 1 else render_scene(scene)
        save_png(tmp / "preview.png", img)

    folder = write_twin(twin, out / twin.scene.name, convex, notes, also=add_preview if preview else None)
    print(f"imported {source} ({twin.format}) to {folder}: {sum(len(o.parts) for o in twin.scene.objects)} parts, "
          f"{sum(len(o.all_fies) for o in twin.scene.objects)} FIEs, {len(twin.geometry)} collision elements kept as given")
    _print_warnings([*twin.warnings, *notes])
    return folder


def _print_warnings(warnings: list, per_code: int = 5) -> None:
    """Each warning on a line, at most ``per_code`` of one code (the rest are counted; the
    report files hold them all)."""
    shown: dict[str, int] = {}
    for w in warnings:
        shown[w.code] = shown.get(w.code, 0) + 1
        if shown[w.code] <= per_code:
            print(f"  warning: {w}")
    for code, n in shown.items():
        if n > per_code:
            print(f"  ... and {n - per_code} more {code} warnings (all of them in the report)")


def _default_threshold() -> float:
    from funart.export.collision import CollisionConfig

    return CollisionConfig().threshold
