"""Read an MJCF model (MuJoCo's own parser and compiler) into a ``SourceFile``.

The whole file is one model rooted at MuJoCo's world body: its own geoms (a floor, walls) are
the root link's geometry, every top-level body hangs from it by its joints (none: fixed; a free
joint: welded at its initial pose, ``floating_base``). The rest pose is ``qpos0`` (joint
``ref`` values), so limits are read relative to it: [range - qpos0].

Collision geometry is every geom that can collide (``contype`` or ``conaffinity`` non-zero),
visual geometry every other geom; mesh geoms keep the mesh MuJoCo loaded (``mesh_vert`` /
``mesh_face``: the file's triangles after ``scale``, not the convex hull MuJoCo collides),
primitives become meshes (``funart.twins.meshes``; a plane becomes a 0.1 m slab of its size, or
100 x 100 m when infinite). Height fields and SDF geoms cannot be turned into meshes here
(``unsupported_geometry``). A mesh file that is missing is reported before compiling, naming the
body, the geom and the path tried. A hinge range within +-pi in a file compiled in degrees is
named ``limit_unit`` (radians written without ``<compiler angle="radian">``). MuJoCo's ``maxhullvert`` is not carried over: FunArt collides
the full convex hull of each mesh.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from funart.errors import FunArtError, TwinFormatError
from funart.twins import meshes
from funart.twins.model import SourceFile, SourceGeometry, SourceJoint, SourceLink, SourceModel, TwinWarning
from funart.twins.urdf import safe_xml_root

WORLD = "world"
PLANE_HALF_M = 50.0
RADIAN_LOOKING = math.pi + 0.01


def _check_mesh_files(path: Path, spec) -> None:
    """A missing mesh file -> one line naming the body, the geom and the path tried."""
    users: dict[str, list[tuple[str, str]]] = {}
    for g in spec.geoms:
        if g.meshname:
            users.setdefault(g.meshname, []).append((g.parent.name or "world", g.name or "(unnamed)"))
    base = Path(spec.modelfiledir or path.parent)
    for m in spec.meshes:
        if not m.file:
            continue
        rel = Path(m.file).name if spec.strippath else m.file
        tried = Path(rel) if Path(rel).is_absolute() else base / (spec.meshdir or "") / rel
        if not tried.is_file():
            body, geom = (users.get(m.name) or [("?", "?")])[0]
            raise TwinFormatError(f"{path.name}: body {body!r} geom {geom!r} mesh {m.file} not found (tried {tried})")


def _names(model, kind, n: int, fallback: str) -> list[str]:
    import mujoco

    return [mujoco.mj_id2name(model, kind, i) or f"{fallback}{i}" for i in range(n)]


def _geom_mesh(model, data, g: int, where: str) -> tuple[object | None, str]:
    """(world-frame mesh or None, kind) of geom ``g`` at the current state."""
    import mujoco

    T = np.eye(4)
    T[:3, :3] = np.asarray(data.geom_xmat[g]).reshape(3, 3)
    T[:3, 3] = data.geom_xpos[g]
    t, s = int(model.geom_type[g]), np.asarray(model.geom_size[g], dtype=np.float64)
    G = mujoco.mjtGeom
    if t == G.mjGEOM_MESH:
        mid = int(model.geom_dataid[g])
        va, vn = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        fa, fn = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
        import trimesh

        mesh, kind = trimesh.Trimesh(np.asarray(model.mesh_vert[va:va + vn], dtype=np.float64), np.asarray(model.mesh_face[fa:fa + fn], dtype=np.int64), process=False), "mesh"
    elif t == G.mjGEOM_BOX:
        mesh, kind = meshes.box(2 * s), "box"
    elif t == G.mjGEOM_SPHERE:
        mesh, kind = meshes.sphere(s[0]), "sphere"
    elif t == G.mjGEOM_CAPSULE:
        mesh, kind = meshes.capsule(s[0], 2 * s[1]), "capsule"
    elif t == G.mjGEOM_CYLINDER:
        mesh, kind = meshes.cylinder(s[0], 2 * s[1]), "cylinder"
    elif t == G.mjGEOM_ELLIPSOID:
        mesh, kind = meshes.ellipsoid(s), "ellipsoid"
    elif t == G.mjGEOM_PLANE:
        mesh, kind = meshes.plane_box(s[0] if s[0] > 0 else PLANE_HALF_M, s[1] if s[1] > 0 else PLANE_HALF_M), "plane"
    else:
        return None, {int(G.mjGEOM_HFIELD): "hfield", int(G.mjGEOM_SDF): "sdf"}.get(t, f"type {t}")
    return mesh.apply_transform(T), kind


def _radians_as_degrees(joint: str, range_deg: np.ndarray) -> list[TwinWarning]:
    """``limit_unit`` for a hinge range that reads as radians in a file compiled in degrees
    (MJCF's default): every bound within pi and not all zero, e.g. range="0 1.57"."""
    lo, hi = (float(v) for v in range_deg)
    if max(abs(lo), abs(hi)) > RADIAN_LOOKING or hi - lo <= 0:
        return []
    return [TwinWarning("limit_unit", f"joint {joint!r}", f"range=\"{lo:.4g} {hi:.4g}\" is in degrees (MJCF's default <compiler angle=\"degree\">): "
                        f"it turns {hi - lo:.3g} deg; if these are radians, add <compiler angle=\"radian\"/>; checked as given")]


def mujoco_message(exc: Exception) -> str:
    """MuJoCo's error text on one line ("XML Error: ...; Element 'include', line 20")."""
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip()) or type(exc).__name__


def load_mjspec(path: Path, error: type[FunArtError], expected: str = ""):
    """MuJoCo's ``MjSpec`` of the MJCF file ``path``; ``error`` naming the file when it is missing
    (``expected`` says what should be there) or does not parse."""
    import mujoco

    if not path.is_file():
        raise error(f"{path}: MJCF file not found{expected}")
    safe_xml_root(path, path.read_bytes(), "mujoco", error)  # the user's XML: no entities or external references reach MuJoCo
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:
        raise error(f"{path}: cannot parse the MJCF: {mujoco_message(exc)}") from None


def read_mjcf(path: str | Path) -> SourceFile:
    """The model of an MJCF file (world frame at ``qpos0``, m)."""
    import mujoco

    path = Path(path)
    spec = load_mjspec(path, TwinFormatError)
    _check_mesh_files(path, spec)
    mesh_files = {m.name: m.file for m in spec.meshes if m.file}
    try:
        model = spec.compile()
    except Exception as exc:
        raise TwinFormatError(f"{path}: the MJCF does not compile in MuJoCo: {mujoco_message(exc)}") from None
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    O = mujoco.mjtObj
    bodies = _names(model, O.mjOBJ_BODY, model.nbody, "body")
    bodies[0] = WORLD
    geoms = _names(model, O.mjOBJ_GEOM, model.ngeom, "geom")
    joints = _names(model, O.mjOBJ_JOINT, model.njnt, "joint")
    mesh_names = _names(model, O.mjOBJ_MESH, model.nmesh, "mesh")
    warnings: list[TwinWarning] = []

    links: dict[str, SourceLink] = {}
    for b in range(model.nbody):
        T = np.eye(4)
        T[:3, :3] = np.asarray(data.xmat[b]).reshape(3, 3)
        T[:3, 3] = data.xpos[b]
        links[bodies[b]] = SourceLink(bodies[b], T)
    for g in range(model.ngeom):
        body = bodies[int(model.geom_bodyid[g])]
        mesh, kind = _geom_mesh(model, data, g, f"{path.name}: geom {geoms[g]!r}")
        collides = bool(model.geom_contype[g] or model.geom_conaffinity[g])
        if mesh is None:
            if collides:
                warnings.append(TwinWarning("unsupported_geometry", f"body {body!r} geom {geoms[g]!r}", f"a {kind} geom cannot be turned into a mesh: left out of the check"))
            continue
        file = mesh_files.get(mesh_names[int(model.geom_dataid[g])]) if kind == "mesh" else None
        sg = SourceGeometry(mesh, body, geoms[g], kind, file, None)
        (links[body].collisions if collides else links[body].visuals).append(sg)

    source_joints: list[SourceJoint] = []
    J = mujoco.mjtJoint
    for b in range(1, model.nbody):
        parent = bodies[int(model.body_parentid[b])]
        adr, n = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        ids = list(range(adr, adr + n)) if n > 0 else []
        types = [int(model.jnt_type[j]) for j in ids]
        name = joints[ids[0]] if ids else f"{bodies[b]}__fixed"
        if types == [int(J.mjJNT_FREE)]:
            warnings.append(TwinWarning("floating_base", f"body {bodies[b]!r}", f"free joint {name!r}: welded at its initial pose"))
            source_joints.append(SourceJoint(name, "fixed", parent, bodies[b], origin=data.xpos[b].copy()))
            continue
        if len(ids) > 1:
            kinds = ", ".join(joints[j] for j in ids)
            source_joints.append(SourceJoint(name, f"{len(ids)} joints on one body ({kinds})", parent, bodies[b], origin=data.xpos[b].copy()))
            continue
        if not ids:
            source_joints.append(SourceJoint(name, "fixed", parent, bodies[b], origin=data.xpos[b].copy()))
            continue
        j = ids[0]
        t = types[0]
        jtype = {int(J.mjJNT_HINGE): "revolute", int(J.mjJNT_SLIDE): "prismatic", int(J.mjJNT_BALL): "ball"}.get(t, "free")
        limits = None
        if jtype in ("revolute", "prismatic") and bool(model.jnt_limited[j]):
            q0 = float(model.qpos0[model.jnt_qposadr[j]])
            lo, hi = (float(v) - q0 for v in model.jnt_range[j])
            limits = (lo, hi)
            if jtype == "revolute" and spec.compiler.degree:
                warnings.extend(_radians_as_degrees(joints[j], np.degrees(model.jnt_range[j])))
        source_joints.append(SourceJoint(name, jtype, parent, bodies[b], axis=np.array(data.xaxis[j]), origin=np.array(data.xanchor[j]), limits=limits))
    model_name = spec.modelname or path.stem
    return SourceFile(path, "mjcf", [SourceModel(model_name, WORLD, links, source_joints)], warnings)
