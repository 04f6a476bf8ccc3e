"""``funart check SCENE_DIR --out OUT_DIR``: MuJoCo joint sweeps of a scene graph, and ``funart plan``.

check: decomposes every body into convex hulls (CoACD, cached with --cache), builds the MuJoCo
model through funart.export, sweeps every joint, writes report.json, summary.md and pictures,
optionally the scene graph with the scores written back, swept-volume meshes and plan checks.
plan: is one joint motion (OBJECT/PART=VALUE) collision-free against the scene and obstacles.
Both also take a user's own twin (URDF, MJCF, USD, or a folder from ``funart assets import``),
checked with its own collision geometry: ``funart.commands.twin_check``.
"""

from __future__ import annotations

import argparse
import logging
import shutil
from pathlib import Path

from funart import exit_codes
from funart.cli import command, existing_path, fraction, non_negative_float, positive_float
from funart.commands.twin_check import add_twin_options, is_twin, refuse_twin_options
from funart.outputs import add_output

log = logging.getLogger(__name__)

_OBSTACLE_HELP = (
    "extra static obstacle KIND:NAME:SIZE@X,Y,Z[,QW,QX,QY,QZ] in the world frame (m): box SIZE = half extents "
    "hx,hy,hz; sphere r; capsule r,half_length; mesh PATH (convex hull). Repeatable."
)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene_dir", type=existing_path, metavar="SCENE_DIR",
                   help="a scene folder holding scene_graph.json (save_scene), or your own twin: a .urdf, an MJCF .xml, a .usd/.usda/.usdc/.usdz")
    p.add_argument("--cache", type=Path, default=None, help="CoACD cache folder (hulls keyed by mesh hash); strongly recommended")
    p.add_argument("--fast-collision", action="store_true", help="coarser, faster CoACD settings (previews; cavities may fill)")
    p.add_argument("--no-room", action="store_true", help="leave the room's floor/walls/ceiling out of the model")
    p.add_argument("--obstacle", action="append", default=[], metavar="SPEC", help=_OBSTACLE_HELP)
    p.add_argument("--obstacles", type=existing_path, default=None, help="JSON list of obstacles (name, kind, size, pos, quat, mesh)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_twin_options(p)


def _configure_check(p: argparse.ArgumentParser) -> None:
    _common(p)
    add_output(p, "--out", required=True, help="output folder (written atomically; see --overwrite)")
    p.add_argument("--clip-ranges", action="store_true", help="clip each predicted joint range to its collision-free interval")
    p.add_argument("--resolve-direction", action="store_true", help="choose the collision-free opening direction of predicted joints")
    p.add_argument("--write-scene", action="store_true", help="write OUT/scene/ with scores (and clipped / resolved joints) written back")
    p.add_argument("--score-ground-truth", action="store_true", help="also write scores on parts without scores (ground truth)")
    p.add_argument("--swept-volumes", action="store_true", help="write OUT/swept/<obj>__<part>.stl: each joint's swept volume over its free range")
    p.add_argument("--plan", action="append", default=[], metavar="OBJ/PART=VALUE",
                   help="also check this joint motion from rest (repeatable; units of the written-back joint)")
    p.add_argument("--fusion", type=existing_path, default=None, help="fusion coefficients JSON (default: the shipped sim_check/fusion.json)")
    p.add_argument("--no-pictures", action="store_true", help="skip the pictures of the worst sweeps")
    p.add_argument("--fail-below", type=fraction, default=None, metavar="CONF", help="exit 1 when a joint's confidence is below CONF")
    p.add_argument("--tolerance-mm", type=non_negative_float, default=2.0, help="penetration beyond rest that counts as a collision (default 2 mm)")
    p.add_argument("--probe-mm", type=positive_float, default=10.0, help="clearance horizon: pairs closer than this report their distance (default 10 mm)")


def _configure_plan(p: argparse.ArgumentParser) -> None:
    _common(p)
    p.description = (p.description or "") + ". SCENE_DIR may also be an exported MJCF scene.xml (values are then the MJCF joints')."
    p.add_argument("motion", nargs="+", metavar="OBJ/PART=VALUE", help="joint motion(s) from rest to VALUE (rad or m)")
    add_output(p, "--json", kind="file", default=None, help="write the answers as JSON here")


def _scene_folder(path: Path) -> Path:
    """SCENE_DIR may name the folder or its scene_graph.json."""
    return path if path.is_dir() else path.parent


def _inputs(args: argparse.Namespace):
    """The scene, the O-Voxel cells of its mask-only parts (a funart predict folder), the obstacles."""
    from funart.errors import InputError
    from funart.prediction_folder import prediction_voxels
    from funart.scene import load_scene

    if args.scene_dir.is_file() and args.scene_dir.suffix.lower() != ".json":
        raise InputError(f"{args.scene_dir}: expected a scene folder (scene_graph.json) or a twin: a .urdf, an MJCF .xml, a .usd/.usda/.usdc/.usdz")
    scene = load_scene(args.scene_dir)
    return scene, prediction_voxels(_scene_folder(args.scene_dir), scene), _obstacles(args)


def _obstacles(args: argparse.Namespace) -> tuple:
    from funart.sim_check.plan_cli import load_obstacles, parse_obstacle

    obstacles = [parse_obstacle(s) for s in args.obstacle]
    if args.obstacles is not None:
        obstacles += load_obstacles(args.obstacles)
    return tuple(obstacles)


def checked_motions(scene, motions: list[str], part_name=None) -> list[tuple[str, str, float]]:
    """Parse OBJ/PART=VALUE motions and check them against the scene before any work: the object
    and part exist, the joint moves, and the value is not far outside its range (more than a full
    turn, or more than the joint's travel beyond its limit: SimCheckError); a value just outside
    the limits is answered with a warning (and "outside the joint limits" in the answer).
    part_name: ``(obj, name) -> part`` for inputs whose motions may name other things (a twin's
    source links and joints, ``Twin.part_name``; KeyError when nothing has that name)."""
    from funart.errors import SimCheckError
    from funart.sim_check.plan_cli import parse_motion

    out = []
    for text in motions:
        obj, part, value = parse_motion(text)
        names = [o.name for o in scene.objects]
        if obj not in names:
            raise SimCheckError(f"motion {text}: the scene has no object {obj}; its objects: {', '.join(names) or 'none'}")
        o = scene.object(obj)
        if part_name is not None:
            try:
                part = part_name(obj, part)
            except KeyError as exc:
                raise SimCheckError(f"motion {text}: {exc.args[0]}") from None
        parts = [p.name for p in o.parts]
        if part not in parts:
            raise SimCheckError(f"motion {text}: object {obj} has no part {part}; its parts: {', '.join(parts) or 'none'}")
        joint = o.part(part).joint
        if joint.type == "fixed":
            raise SimCheckError(f"motion {text}: {obj}/{part} has a fixed joint; nothing can move")
        checked_value(text, value, joint.type == "prismatic", joint.limits)
        out.append((obj, part, value))
    return out


def checked_value(text: str, value: float, prismatic: bool, limits: tuple[float, float] | None) -> None:
    """A motion's value against its joint: more than a full turn, or more than the joint's travel
    beyond a limit, is a SimCheckError; just outside the limits a warning."""
    import math

    from funart.errors import SimCheckError

    unit = "m" if prismatic else "rad"
    if not prismatic and abs(value) > 2 * math.pi:
        raise SimCheckError(f"motion {text}: {value:g} rad is more than a full turn")
    if limits is not None:
        lo, hi = limits
        travel = max(hi - lo, 1e-3)
        if value < lo - travel or value > hi + travel:
            raise SimCheckError(f"motion {text}: {value:g} {unit} is far outside the joint's range [{lo:g}, {hi:g}] {unit}")
        if not lo - 1e-9 <= value <= hi + 1e-9:
            log.warning("motion %s: %g %s is outside the joint's range [%g, %g] %s", text, value, unit, lo, hi, unit)


def _checked_mjcf_motions(sim, motions: list[str]) -> list[tuple[str, str, float]]:
    """checked_motions for an exported MJCF (no scene graph): the joint ``OBJ__PART`` and its range."""
    import mujoco

    from funart.sim_check.plan_cli import parse_motion

    out = []
    for text in motions:
        obj, part, value = parse_motion(text)
        j = sim.joint_id(obj, part)
        limits = tuple(float(x) for x in sim.model.jnt_range[j]) if sim.model.jnt_limited[j] else None
        checked_value(text, value, int(sim.model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_SLIDE), limits)
        out.append((obj, part, value))
    return out


def _collision_config(args: argparse.Namespace):
    from funart.export.collision import FAST_CONFIG, CollisionConfig

    return FAST_CONFIG if args.fast_collision else CollisionConfig()


def _plan(sim, scene, text: str) -> dict:
    from funart.sim_check.plan import check_scene_motion
    from funart.sim_check.plan_cli import parse_motion

    obj, part, value = parse_motion(text)
    return check_scene_motion(sim, scene, obj, part, value).to_dict()


def _plan_line(r: dict) -> str:
    if r["free"]:
        return f"{r['object']}/{r['part']} -> {r['target']:.4g}: free" + ("" if r["within_limits"] else " (outside the joint limits)")
    b = r["first_block"]
    return f"{r['object']}/{r['part']} -> {r['target']:.4g}: BLOCKED at {b['value']:.4g} by {b['partner']} ({b['partner_class']}, {1000 * b['penetration_m']:.1f} mm)"


@command("check", "Sweep every joint of a scene graph in MuJoCo: collisions, plausibility flags, confidence, reports", _configure_check)
def run_check(args: argparse.Namespace) -> int:
    import json

    from funart.fsio import atomic_output_dir, atomic_write_text
    from funart.pipeline.verification import verify
    from funart.scene import write_scene
    from funart.sim_check.confidence import load_fusion
    from funart.sim_check.plan import swept_volume
    from funart.sim_check.report import write_report
    from funart.sim_check.runner import CheckConfig, model_interval
    from funart.sim_check.sweep import SweepConfig

    probe = args.probe_mm / 1000.0
    sweep = SweepConfig(probe_m=probe, penetration_tol_m=args.tolerance_mm / 1000.0, rest_touch_m=min(0.005, probe))
    if is_twin(args.scene_dir):
        from funart.commands.twin_check import run_twin_check

        return run_twin_check(args, sweep, _obstacles(args))
    refuse_twin_options(args)
    fusion = load_fusion(args.fusion)
    scene, voxels, obstacles = _inputs(args)
    checked_motions(scene, args.plan)  # before the sweeps
    config = CheckConfig(sweep=sweep, include_room=not args.no_room, resolve_direction=args.resolve_direction,
                         engine="mujoco" if args.swept_volumes or args.plan else "auto")  # swept volumes and plans run in MuJoCo
    written = args.write_scene or args.clip_ranges or args.resolve_direction
    found = verify(scene, voxels=voxels, collision_config=_collision_config(args), cache_dir=args.cache, check=config, obstacles=obstacles,
                   fusion=fusion, write_back=written, clip_ranges=args.clip_ranges, score_ground_truth=args.score_ground_truth,
                   meshes=True, progress=not args.quiet)  # meshes: visible bodies for the pictures and a written-back scene
    report, sim = found.report, found.sim
    with atomic_output_dir(args.out) as tmp:
        if args.swept_volumes:
            for js in report.joints:
                lo, hi = model_interval(sim, scene, js)
                sv = swept_volume(sim, js.object, js.part, lo, hi)
                path = tmp / "swept" / f"{js.object}__{js.part}.stl"
                path.parent.mkdir(parents=True, exist_ok=True)
                sv.mesh.export(path)
        if written:
            write_scene(scene, tmp / "scene")
            for obj in scene.objects:  # a predicted scene's O-Voxels (its masks index them) travel with it
                rel = obj.extras.get("prediction", {}).get("ovoxel")  # validated by prediction_voxels
                if rel is not None:
                    (tmp / "scene" / rel).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(_scene_folder(args.scene_dir) / rel, tmp / "scene" / rel)
            atomic_write_text(tmp / "changes.txt", "\n".join(found.changes) + ("\n" if found.changes else ""))
        write_report(report, scene, tmp, pictures=not args.no_pictures)
        # plans in the units of the written-back joints (a resolved direction flips the axis)
        plans = [_plan(sim, scene, text) for text in args.plan]
        if plans:
            atomic_write_text(tmp / "plans.json", json.dumps(plans, indent=1) + "\n")
    joints = report.joints
    flagged = [j for j in joints if j.flags]
    print(f"{len(joints)} joints swept in {report.timings.get('sweep_s', 0.0):.2f} s, {len(flagged)} flagged; report in {args.out}")
    if not joints:
        print("result: EMPTY RESULT: the scene has no movable joint to sweep")
    else:
        print(f"result: {'NOT VERIFIED' if flagged else 'VERIFIED'}: {len(joints) - len(flagged)} of {len(joints)} joints verified, {len(flagged)} flagged")
    for j in sorted(flagged, key=lambda j: j.confidence or 0.0)[:10]:
        print(f"  {j.object}/{j.part}: confidence {j.confidence:.3f} flags {', '.join(j.flags)}")
    for r in plans:
        print("  plan " + _plan_line(r))
    if args.fail_below is not None and any((j.confidence or 0.0) < args.fail_below for j in joints):
        return exit_codes.NO
    return exit_codes.EMPTY if not joints else exit_codes.FLAGGED if flagged else exit_codes.OK


def _exported_mjcf(path: Path) -> bool:
    """An MJCF written by funart export (bodies ``{obj}__base``, hull geoms ``{obj}__{body}__hull{i}``)."""
    if not path.is_file() or path.suffix.lower() != ".xml" or b"<mujoco" not in path.read_bytes()[:4096].lower():
        return False
    text = path.read_text(errors="replace")
    return '__base"' in text and "__hull0" in text


@command("plan", "Check whether joint motions (OBJ/PART=VALUE) are collision-free against the scene and obstacles", _configure_plan)
def run_plan(args: argparse.Namespace) -> int:
    import json

    from funart.fsio import atomic_write_text
    from funart.sim_check.runner import CheckConfig, build_sim

    if _exported_mjcf(args.scene_dir):  # the exporter's naming contract, model units
        from funart.sim_check.model import SimModel
        from funart.sim_check.plan import check_motion

        refuse_twin_options(args)
        sim = SimModel.from_mjcf(args.scene_dir, obstacles=_obstacles(args))
        results = [check_motion(sim, *motion).to_dict() for motion in _checked_mjcf_motions(sim, args.motion)]
    elif is_twin(args.scene_dir):  # a user's own URDF / MJCF / USD, its own collision geometry
        from funart.commands.twin_check import twin_plans

        results = twin_plans(args, _obstacles(args))
    else:
        from funart.export.collision import decompose_scene
        from funart.pipeline.verification import attach_meshes

        refuse_twin_options(args)
        scene, voxels, obstacles = _inputs(args)
        checked_motions(scene, args.motion)  # before the decomposition
        collision = decompose_scene(scene, _collision_config(args), cache_dir=args.cache, progress=not args.quiet, voxels=voxels)
        attach_meshes(scene, collision)
        sim, _ = build_sim(scene, collision, CheckConfig(include_room=not args.no_room), obstacles)
        results = [_plan(sim, scene, text) for text in args.motion]
    for r in results:
        print(_plan_line(r))
        if r.get("note"):  # a twin whose collision geometry overlaps at the start
            print(f"  note: {r['note']}")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(results, indent=1) + "\n")
    return exit_codes.OK if all(r["free"] for r in results) else exit_codes.NO
