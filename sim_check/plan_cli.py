"""The plan check's text forms, as ``funart plan`` / ``funart check --obstacle`` read them.

- a motion ``OBJECT/PART=VALUE`` (rad or m): ``parse_motion``;
- an obstacle ``KIND:NAME:SIZE@X,Y,Z[,QW,QX,QY,QZ]``: ``parse_obstacle``;
- a JSON list of obstacles: ``load_obstacles``.

Bad text raises SimCheckError naming the text and what was expected.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from funart.errors import SimCheckError, shown
from funart.geometry import make_transform, matrix_from_quat
from funart.sim_check.model import Obstacle
from funart.sim_check.plan import check_finite


def parse_motion(text: str) -> tuple[str, str, float]:
    """``"obj/part=value"`` -> (obj, part, value); value in rad or m."""
    head, sep, value = str(text).partition("=")
    obj, slash, part = head.partition("/")
    if not sep or not slash or not obj or not part:
        raise SimCheckError(f"motion {text!r}: expected OBJECT/PART=VALUE, e.g. cab/door=1.2")
    try:
        v = float(value)
    except ValueError:
        raise SimCheckError(f"motion {text!r}: value {shown(value)} is not a number") from None
    return obj, part, check_finite(v, f"motion {text!r}: value")


def _floats(text: str, where: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise SimCheckError(f"{where}: {text!r} is not a comma-separated list of numbers") from None


def _pose(pos: list[float], quat: list[float] | None, where: str) -> np.ndarray:
    """(4, 4) T_world_geom from a position and an optional (w, x, y, z) quaternion."""
    if len(pos) != 3:
        raise SimCheckError(f"{where}: a position needs 3 numbers, got {pos}")
    R = np.eye(3)
    if quat:
        q = np.asarray(quat, dtype=np.float64)
        if q.shape != (4,) or not np.linalg.norm(q) > 0:
            raise SimCheckError(f"{where}: a quaternion needs 4 numbers (w, x, y, z), not all zero, got {quat}")
        R = matrix_from_quat(q)
    return make_transform(R, np.asarray(pos, dtype=np.float64))


def parse_obstacle(text: str) -> Obstacle:
    """``KIND:NAME:SIZE@X,Y,Z[,QW,QX,QY,QZ]`` -> Obstacle (world frame, m).

    box SIZE = half extents hx,hy,hz; sphere SIZE = r; capsule SIZE = r,half_length (local z);
    mesh SIZE = a mesh file path (its convex hull is used). Example: ``box:arm:0.05,0.05,0.3@0.2,-0.6,0.5``.
    """
    import trimesh

    where = f"obstacle {text!r}"
    parts = str(text).split(":", 2)
    if len(parts) != 3 or "@" not in parts[2]:
        raise SimCheckError(f"{where}: expected KIND:NAME:SIZE@X,Y,Z[,QW,QX,QY,QZ]")
    kind, name, rest = parts
    size_text, pose_text = rest.rsplit("@", 1)
    pose = _floats(pose_text, where)
    T = _pose(pose[:3], pose[3:] or None, where)
    if kind == "mesh":
        try:
            mesh = trimesh.load(size_text, force="mesh")
        except Exception as exc:
            raise SimCheckError(f"{where}: cannot read mesh {size_text!r}: {exc}") from exc
        return Obstacle(name, "mesh", (), T, mesh)
    return Obstacle(name, kind, tuple(_floats(size_text, where)), T)  # type: ignore[arg-type]


def load_obstacles(path) -> list[Obstacle]:
    """Obstacles from a JSON file: a list of {"name", "kind", "size", "pos", "quat" (w,x,y,z),
    "mesh" (path, for kind "mesh", relative to the file)} or {"T_world_geom": 4x4}."""
    import trimesh

    path = Path(path)
    try:
        items = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SimCheckError(f"{path}: cannot read obstacles JSON: {exc}") from exc
    if not isinstance(items, list):
        raise SimCheckError(f"{path}: expected a JSON list of obstacles")
    out = []
    for i, it in enumerate(items):
        where = f"{path}[{i}]"
        if not isinstance(it, dict) or "name" not in it or "kind" not in it:
            raise SimCheckError(f"{where}: expected an object with 'name' and 'kind'")
        if "T_world_geom" in it:
            T = np.asarray(it["T_world_geom"], dtype=np.float64)
        else:
            T = _pose(list(it.get("pos", [0, 0, 0])), it.get("quat"), where)
        mesh = None
        if it["kind"] == "mesh":
            mesh_path = path.parent / str(it.get("mesh", ""))
            try:
                mesh = trimesh.load(mesh_path, force="mesh")
            except Exception as exc:
                raise SimCheckError(f"{where}: cannot read mesh {mesh_path}: {exc}") from exc
        out.append(Obstacle(str(it["name"]), it["kind"], tuple(it.get("size", ())), T, mesh))
    return out


__all__ = ["load_obstacles", "parse_motion", "parse_obstacle"]
