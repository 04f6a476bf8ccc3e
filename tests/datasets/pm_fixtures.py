"""Tiny PartNet-Mobility object folders written by tests: box meshes, a URDF and the annotation
files a test asks for (none, some or all). Native PartNet frame: Y up, front at +z; the base link
is fixed to the URDF root with rpy (pi/2, 0, -pi/2), as published."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh

BASE_JOINT = """  <link name="base"/>
  <joint name="joint_base" type="fixed">
    <origin rpy="1.570796326794897 0 -1.570796326794897" xyz="0 0 0"/>
    <child link="{frame}"/><parent link="base"/>
  </joint>
"""


def write_box(path: Path, lo, hi) -> None:
    box = trimesh.creation.box(bounds=np.array([lo, hi], dtype=float))
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in box.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in box.faces]
    path.write_text("\n".join(lines) + "\n")


def visual(name: str, stem: str, offset=(0.0, 0.0, 0.0)) -> str:
    return (
        f'<visual name="{name}"><origin xyz="{offset[0]} {offset[1]} {offset[2]}"/>'
        f'<geometry><mesh filename="textured_objs/{stem}.obj"/></geometry></visual>'
    )


def link(name: str, *visuals: str) -> str:
    return f'  <link name="{name}">{"".join(visuals)}</link>\n'


def joint(name: str, kind: str, child: str, parent: str, origin=(0.0, 0.0, 0.0), axis=(0, 1, 0), limits=(0.0, 1.5)) -> str:
    lim = f'<limit lower="{limits[0]}" upper="{limits[1]}"/>' if kind in ("revolute", "prismatic") else ""
    return (
        f'  <joint name="{name}" type="{kind}"><origin xyz="{origin[0]} {origin[1]} {origin[2]}"/>'
        f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/><child link="{child}"/><parent link="{parent}"/>{lim}</joint>\n'
    )


def write_object(folder: Path, boxes: dict, body: str, frame: str, *, result=None, semantics: str | None = None,
                 mobility=None, meta=None, object_meta=None) -> Path:
    """One object folder: ``boxes`` stem -> (lo, hi) native units, ``body`` the URDF's links and
    joints (the frame link ``frame`` is fixed to the root), and the annotation files given."""
    (folder / "textured_objs").mkdir(parents=True)
    for stem, (lo, hi) in boxes.items():
        write_box(folder / "textured_objs" / f"{stem}.obj", lo, hi)
    urdf = f'<?xml version="1.0" ?>\n<robot name="fixture">\n{BASE_JOINT.format(frame=frame)}{body}</robot>\n'
    (folder / "mobility.urdf").write_text(urdf)
    for name, content in (("result.json", result), ("mobility_v2.json", mobility), ("meta.json", meta), ("object_meta_info.json", object_meta)):
        if content is not None:
            (folder / name).write_text(json.dumps(content))
    if semantics is not None:
        (folder / "semantics.txt").write_text(semantics)
    return folder


def leaf(i: int, name: str, objs: list[str]) -> dict:
    return {"id": i, "name": name, "text": name, "objs": objs}


def node(i: int, name: str, children: list[dict]) -> dict:
    return {"id": i, "name": name, "text": name, "children": children}
