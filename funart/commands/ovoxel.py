"""``funart ovoxel-from-mesh``, ``funart ovoxel-from-map`` and ``funart ovoxel-to-mesh``: TRELLIS.2 O-Voxel conversions."""

from __future__ import annotations

import argparse
import json
import logging

from funart.cli import command, existing_path
from funart.errors import InputError, listed
from funart.outputs import add_output

log = logging.getLogger(__name__)


def _resolution(text: str) -> int:
    from funart.ovoxel.format import RESOLUTION_PRESETS

    if text in RESOLUTION_PRESETS:
        return RESOLUTION_PRESETS[text]
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer or one of {listed(sorted(RESOLUTION_PRESETS))}") from None
    if value < 2:
        raise argparse.ArgumentTypeError(f"{text!r}: the resolution must be >= 2")
    return value


def _add_resolution_option(p: argparse.ArgumentParser) -> None:
    """--resolution of ``ovoxel-from-mesh`` and ``ovoxel-from-map`` (one CPU-sized default for both)."""
    p.add_argument("--resolution", type=_resolution, default=256, help="grid R: an integer or cpu64/cpu128/cpu256/paper (default 256)")


def _configure_from_mesh(p: argparse.ArgumentParser) -> None:
    p.add_argument("mesh", type=existing_path, metavar="MESH", help="triangle mesh file (PLY/OBJ/GLB/STL...), metric object frame")
    add_output(p, "--out", kind="file", required=True, metavar="OVOXEL_NPZ", help="output O-Voxel .npz")
    _add_resolution_option(p)
    p.add_argument("--quantize", action="store_true", help="store vertices as the TRELLIS.2 toolkit's uint8 (default float32)")


@command("ovoxel-from-mesh", "Convert a mesh into a TRELLIS.2 O-Voxel (QEF converter, canonical frame fitted with margin 0.99999).", _configure_from_mesh)
def run_from_mesh(args: argparse.Namespace) -> int:
    import trimesh

    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel, write_ovoxel

    try:
        mesh = trimesh.load(args.mesh, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise InputError(f"{args.mesh}: cannot read a mesh ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{args.mesh}: no triangles found")
    ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=args.resolution))
    write_ovoxel(args.out, ov, quantize=args.quantize)
    print(f"wrote {len(ov)} active voxels (R={ov.resolution}, {len(mesh.faces)} faces) to {args.out}")
    return 0


def _configure_from_map(p: argparse.ArgumentParser) -> None:
    p.add_argument("map", type=existing_path, metavar="MAP_DIR", help="instance TSDF map folder written by 'funart map'")
    add_output(p, "--out", required=True, metavar="OUT_DIR", help="output folder (written atomically; see --overwrite): instance_<id>.npz + ovoxels.json")
    _add_resolution_option(p)
    p.add_argument("--grow", type=float, default=0.0, metavar="M", help="surface-following growth radius around the instance points, m (default 0: off)")
    p.add_argument("--min-frames", type=int, default=0, help="skip instances seen in fewer frames (default 0)")


@command("ovoxel-from-map", "Convert every object instance of a TSDF map into an O-Voxel (direct TSDF route, no mesh).", _configure_from_map)
def run_from_map(args: argparse.Namespace) -> int:
    from funart.fsio import atomic_output_dir
    from funart.mapping import extract_objects, load_map
    from funart.ovoxel import TSDFToOVoxelConfig, tsdf_to_ovoxel_with_stats, write_ovoxel

    tsdf = load_map(args.map)
    objects = extract_objects(tsdf, min_frames_seen=args.min_frames)
    cfg = TSDFToOVoxelConfig(resolution=args.resolution, grow_m=args.grow)
    summary = []
    with atomic_output_dir(args.out) as tmp:
        for o in objects:
            ov, stats = tsdf_to_ovoxel_with_stats(tsdf, o.points_world, o.canonicalization, cfg)
            name = f"instance_{o.instance_id}.npz"
            write_ovoxel(tmp / name, ov)
            summary.append({**o.to_dict(), "file": name, "resolution": ov.resolution, "active_voxels": len(ov),
                            "edges_crossed": stats.edges_crossed, "seconds": round(stats.seconds, 3)})
            log.info("instance %d (%s): %d voxels", o.instance_id, o.gt_name, len(ov))
        (tmp / "ovoxels.json").write_text(json.dumps({"map": str(args.map), "objects": summary}, indent=2) + "\n")
    print(f"wrote {len(summary)} O-Voxels (R={args.resolution}) to {args.out}")
    return 0


def _configure_to_mesh(p: argparse.ArgumentParser) -> None:
    p.add_argument("ovoxel", type=existing_path, metavar="OVOXEL_NPZ", help="O-Voxel .npz")
    add_output(p, "--out", kind="file", required=True, metavar="MESH", help="output mesh (format from the suffix, e.g. .ply, .obj, .glb)")
    p.add_argument("--frame", choices=("metric", "canonical"), default="metric", help="output coordinates (default metric)")


@command("ovoxel-to-mesh", "Extract the dual-contouring mesh of an O-Voxel.", _configure_to_mesh)
def run_to_mesh(args: argparse.Namespace) -> int:
    from funart.fsio import atomic_write_bytes
    from funart.ovoxel import ovoxel_to_mesh, read_ovoxel

    mesh = ovoxel_to_mesh(read_ovoxel(args.ovoxel), frame=args.frame)
    mesh.remove_unreferenced_vertices()
    suffix = args.out.suffix.lstrip(".").lower()
    if not suffix:
        raise InputError(f"{args.out}: give a file suffix (.ply, .obj, .glb, ...) to choose the format")
    try:
        data = mesh.export(file_type=suffix)
    except (ValueError, KeyError) as exc:
        raise InputError(f"{args.out}: cannot write format {suffix!r} ({exc})") from exc
    atomic_write_bytes(args.out, data if isinstance(data, bytes) else data.encode("utf-8"))
    print(f"wrote {len(mesh.faces)} faces ({args.frame}) to {args.out}")
    return 0
