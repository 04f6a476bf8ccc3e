"""Tiny hand-written twins (boxes and OBJ files) for the twin readers' tests.

``box_cabinet_urdf`` writes a 0.4 x 0.3 x 0.3 m open-front carcass made of five box collision
elements (convex pieces), a drawer (prismatic along -Y, front panel as an OBJ mesh, 3 mm
clearance) and a fixed "drawer_handle" link, so every test can swap one piece of it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

W, D, H, T = 0.4, 0.3, 0.3, 0.015
GAP = 0.003
# Where ``export_scene`` writes each format of the twin pair (tests/twins/conftest.py), relative to its folder.
TWIN_FILES = {"urdf": "urdf/ns/ns.urdf", "mjcf": "mjcf/scene.xml", "usd": "usd/scene.usda"}
DRAWER_LIMIT = '<limit lower="0" upper="0.2" effort="10" velocity="1"/>'


def box_mesh(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2))


def write_obj(path: Path, mesh: trimesh.Trimesh) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False))
    return path


def _box(lo, hi) -> str:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c, s = (lo + hi) / 2, hi - lo
    return f'<origin xyz="{c[0]:.6g} {c[1]:.6g} {c[2]:.6g}"/><geometry><box size="{s[0]:.6g} {s[1]:.6g} {s[2]:.6g}"/></geometry>'


def carcass_boxes():
    x0, x1, y0, y1 = -W / 2, W / 2, -D / 2, D / 2
    return [((x0, y0, 0), (x1, y1, T)), ((x0, y0, H - T), (x1, y1, H)), ((x0, y0, T), (x0 + T, y1, H - T)),
            ((x1 - T, y0, T), (x1, y1, H - T)), ((x0 + T, y1 - T, T), (x1 - T, y1, H - T))]


def drawer_front() -> trimesh.Trimesh:
    """The drawer's front panel in the drawer link's frame (= the carcass frame at rest)."""
    return box_mesh((-W / 2 + T + GAP, -D / 2, T + GAP), (W / 2 - T - GAP, -D / 2 + T, H - T - GAP))


def drawer_body_boxes():
    x0, x1 = -W / 2 + T + GAP, W / 2 - T - GAP
    return [((x0, -D / 2 + T, T + GAP), (x1, D / 2 - T - GAP, T + GAP + 0.01))]  # the drawer's bottom


def box_cabinet_urdf(folder: Path, front_uri: str | None = "meshes/front.obj", drawer_limit: str | None = DRAWER_LIMIT,
                     drawer_type: str = "prismatic", front_mesh: trimesh.Trimesh | None = None, scale: str | None = None,
                     write_front: bool = True, name: str = "boxcab") -> Path:
    """Write ``folder/<name>.urdf`` (and the front panel OBJ under ``folder/meshes``); returns the URDF."""
    folder.mkdir(parents=True, exist_ok=True)
    if write_front:
        write_obj(folder / "meshes" / "front.obj", drawer_front() if front_mesh is None else front_mesh)
    carcass = "".join(f'<collision name="panel{i}">{_box(lo, hi)}</collision><visual>{_box(lo, hi)}</visual>' for i, (lo, hi) in enumerate(carcass_boxes()))
    scale_attr = f' scale="{scale}"' if scale else ""
    front = (f'<collision name="front"><geometry><mesh filename="{front_uri}"{scale_attr}/></geometry></collision>'
             f'<visual><geometry><mesh filename="{front_uri}"{scale_attr}/></geometry></visual>') if front_uri else ""
    body = "".join(f'<collision name="bottom">{_box(lo, hi)}</collision>' for lo, hi in drawer_body_boxes())
    limit = drawer_limit or ""
    handle = _box((-0.05, -D / 2 - 0.02, 0.14), (0.05, -D / 2 - 0.005, 0.16))
    text = f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="carcass">{carcass}</link>
  <link name="drawer">{front}{body}</link>
  <link name="drawer_handle"><collision name="grip">{handle}</collision><visual>{handle}</visual></link>
  <joint name="drawer_slide" type="{drawer_type}"><parent link="carcass"/><child link="drawer"/><origin xyz="0 0 0"/><axis xyz="0 -1 0"/>{limit}</joint>
  <joint name="handle_fixed" type="fixed"><parent link="drawer"/><child link="drawer_handle"/></joint>
</robot>
"""
    path = folder / f"{name}.urdf"
    path.write_text(text)
    return path
