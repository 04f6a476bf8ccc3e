"""Cross-format agreement: the exported URDF, MJCF and USD describe the same joints.

Each file is read back by an independent parser and every non-fixed joint becomes a
:class:`JointRecord` in the WORLD frame at rest: URDF and MJCF are compiled by MuJoCo (world
axis ``xaxis`` and anchor ``xanchor`` after ``mj_kinematics``); USD goes through UsdPhysics'
own parser (``LoadUsdPhysicsFromRange``: body poses and local joint frames), because MuJoCo
4.0.1's pip wheel has no USD decoder (``MjSpec.from_file("x.usda")``: "could not find decoder").
The scene graph itself is the reference. For every pair of sources the report compares joint
sets, types (revolute / continuous / prismatic), axes with their sign (angle), anchors of
rotational joints (distance of one anchor to the other's axis line) and ranges (USD degrees
converted back). Disagreements name the joint and both values.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from funart.errors import ExportError, listed
from funart.geometry import as_transform, matrix_from_quat, point_line_distance, transform_points
from funart.scene import SceneGraph

log = logging.getLogger(__name__)

REFERENCE = "scene"


@dataclass(frozen=True)
class JointRecord:
    """One joint as read from one source, world frame at rest (m, rad)."""

    name: str
    type: str  # revolute | continuous | prismatic
    axis: tuple[float, float, float]
    anchor: tuple[float, float, float]
    lower: float | None = None
    upper: float | None = None


@dataclass(frozen=True)
class Tolerance:
    axis_rad: float = 1e-4
    anchor_m: float = 1e-4
    range_rad: float = 1e-4
    range_m: float = 1e-5


@dataclass(frozen=True)
class Disagreement:
    joint: str
    field: str  # presence | type | axis | anchor | range
    source_a: str
    source_b: str
    value_a: object
    value_b: object
    detail: str = ""

    def __str__(self) -> str:
        return f"joint {self.joint!r} {self.field}: {self.source_a}={self.value_a} vs {self.source_b}={self.value_b} {self.detail}".strip()


@dataclass
class AgreementReport:
    sources: list[str]
    records: dict[str, dict[str, JointRecord]] = field(default_factory=dict)
    disagreements: list[Disagreement] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.disagreements

    def raise_if_disagree(self) -> None:
        if self.disagreements:
            lines = "\n  ".join(str(d) for d in self.disagreements[:20])
            raise ExportError(f"exported formats disagree on {len(self.disagreements)} joint properties:\n  {lines}")

    def to_dict(self) -> dict:
        return {
            "ok": self.ok,
            "sources": self.sources,
            "joints": {src: {n: asdict(r) for n, r in recs.items()} for src, recs in self.records.items()},
            "disagreements": [{**asdict(d), "value_a": _jsonable(d.value_a), "value_b": _jsonable(d.value_b)} for d in self.disagreements],
            "skipped": self.skipped,
        }


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, tuple):
        return list(v)
    return v


def _vec(v) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=np.float64).reshape(3)
    return (float(a[0]), float(a[1]), float(a[2]))


# ------------------------------------------------------------------------------------------------
# readers
# ------------------------------------------------------------------------------------------------
def joints_from_scene(scene: SceneGraph) -> dict[str, JointRecord]:
    """The reference: every non-fixed joint of the scene graph in the world frame, parts' and
    those of the jointed FIEs the exporters write as links (``funart.export.fie_links``)."""
    from funart.export.names import joint_name

    out = {}
    for obj in scene.objects:
        moving = [(p.name, p.joint) for p in obj.parts if p.joint.type != "fixed"]
        moving += [(f.name, f.joint) for owner, f in obj.jointed_fies
                   if f.face_indices is not None and (obj.base_mesh if owner is None else owner.mesh) is not None]
        for key, j in moving:
            name = joint_name(obj.name, key)
            out[name] = JointRecord(
                name, j.type, _vec(obj.T_world_obj[:3, :3] @ j.axis_array), _vec(transform_points(obj.T_world_obj, j.origin_array)), j.lower, j.upper
            )
    return out


def joints_from_mujoco(model, T_world_model: np.ndarray | None = None) -> dict[str, JointRecord]:
    """Hinge and slide joints of a compiled ``MjModel`` at qpos0, mapped by ``T_world_model``."""
    import mujoco

    T = as_transform(T_world_model)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    out = {}
    hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
    for i in range(model.njnt):
        jtype = int(model.jnt_type[i])
        if jtype not in (hinge, slide):
            continue
        limited = bool(model.jnt_limited[i])
        kind = "prismatic" if jtype == slide else ("revolute" if limited else "continuous")
        lo, hi = (float(model.jnt_range[i][0]), float(model.jnt_range[i][1])) if limited else (None, None)
        name = model.joint(i).name
        out[name] = JointRecord(name, kind, _vec(T[:3, :3] @ data.xaxis[i]), _vec(transform_points(T, data.xanchor[i])), lo, hi)
    return out


def joints_from_urdf(path: str | Path, scene: SceneGraph) -> dict[str, JointRecord]:
    """Compile a URDF in MuJoCo. ``scene.urdf`` is in the world frame; a per-object
    ``<obj>.urdf`` is in its object frame and is placed by that object's ``T_world_obj``; a folder
    means every per-object URDF in it."""
    import mujoco

    from funart.export.urdf import SCENE_URDF

    path = Path(path)
    if path.is_dir():
        out: dict[str, JointRecord] = {}
        for obj in scene.objects:
            out.update(joints_from_urdf(path / obj.name / f"{obj.name}.urdf", scene))
        return out
    model = mujoco.MjModel.from_xml_path(str(path))
    T = None if path.name == SCENE_URDF else scene.object(path.stem).T_world_obj
    return joints_from_mujoco(model, T)


def joints_from_mjcf(path: str | Path) -> dict[str, JointRecord]:
    import mujoco

    return joints_from_mujoco(mujoco.MjModel.from_xml_path(str(path)))


def joints_from_usd(path: str | Path) -> dict[str, JointRecord]:
    """Read revolute / prismatic joints back through UsdPhysics' parser (world frame at rest).

    World frame of joint frame 0 = pose of body0 (world when absent) x (localPos0, localRot0);
    the joint axis is that frame's X / Y / Z. Revolute limits are converted from degrees; a
    revolute joint without (finite, enabled) limits is continuous.
    """
    from pxr import Usd, UsdPhysics

    from funart.export.validate import load_usd_physics, quat_from_gf

    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise ExportError(f"{path}: usd-core could not open the stage")
    parsed = load_usd_physics(stage)
    poses = {}
    if UsdPhysics.ObjectType.RigidBody in parsed:
        for p, d in zip(*parsed[UsdPhysics.ObjectType.RigidBody]):
            T = np.eye(4)
            T[:3, :3] = matrix_from_quat(quat_from_gf(d.rotation))
            T[:3, 3] = np.array(d.position, dtype=np.float64)
            poses[str(p)] = T
    axes = {UsdPhysics.Axis.X: np.array([1.0, 0, 0]), UsdPhysics.Axis.Y: np.array([0, 1.0, 0]), UsdPhysics.Axis.Z: np.array([0, 0, 1.0])}
    out = {}
    for kind, label in ((UsdPhysics.ObjectType.RevoluteJoint, "revolute"), (UsdPhysics.ObjectType.PrismaticJoint, "prismatic")):
        if kind not in parsed:
            continue
        for p, d in zip(*parsed[kind]):
            body0 = str(d.body0) if not d.body0.isEmpty else None
            T_world_body = poses.get(body0, np.eye(4)) if body0 else np.eye(4)
            local = np.eye(4)
            local[:3, :3] = matrix_from_quat(quat_from_gf(d.localPose0Orientation))
            local[:3, 3] = np.array(d.localPose0Position, dtype=np.float64)
            frame = T_world_body @ local
            axis = frame[:3, :3] @ axes[d.axis]
            lim = d.limit
            finite = lim.enabled and math.isfinite(lim.lower) and math.isfinite(lim.upper) and abs(lim.lower) < 1e30 and abs(lim.upper) < 1e30
            jtype, lo, hi = label, None, None
            if label == "revolute":
                if finite:
                    lo, hi = math.radians(lim.lower), math.radians(lim.upper)
                else:
                    jtype = "continuous"
            elif finite:
                lo, hi = float(lim.lower), float(lim.upper)
            name = p.name
            out[name] = JointRecord(name, jtype, _vec(axis), _vec(frame[:3, 3]), lo, hi)
    return out


# ------------------------------------------------------------------------------------------------
# comparison
# ------------------------------------------------------------------------------------------------
def compare(a: dict[str, JointRecord], b: dict[str, JointRecord], name_a: str, name_b: str, tol: Tolerance = Tolerance()) -> list[Disagreement]:
    """Disagreements between two sources' joints (see the module docstring)."""
    out: list[Disagreement] = []
    for name in sorted(set(a) | set(b)):
        ra, rb = a.get(name), b.get(name)
        if ra is None or rb is None:
            out.append(Disagreement(name, "presence", name_a, name_b, ra is not None, rb is not None, "joint missing in one source"))
            continue
        if ra.type != rb.type:
            out.append(Disagreement(name, "type", name_a, name_b, ra.type, rb.type))
            continue
        ax_a, ax_b = np.asarray(ra.axis), np.asarray(rb.axis)
        angle = float(np.arccos(np.clip(np.dot(ax_a, ax_b) / (np.linalg.norm(ax_a) * np.linalg.norm(ax_b)), -1.0, 1.0)))
        if angle > tol.axis_rad:
            out.append(Disagreement(name, "axis", name_a, name_b, ra.axis, rb.axis, f"(angle {math.degrees(angle):.4g} deg)"))
        if ra.type in ("revolute", "continuous"):
            dist = float(point_line_distance(np.asarray(rb.anchor), np.asarray(ra.anchor), ax_a))
            if dist > tol.anchor_m:
                out.append(Disagreement(name, "anchor", name_a, name_b, ra.anchor, rb.anchor, f"({dist:.3g} m off the axis line)"))
        range_tol = tol.range_m if ra.type == "prismatic" else tol.range_rad
        if (ra.lower is None) != (rb.lower is None):
            out.append(Disagreement(name, "range", name_a, name_b, (ra.lower, ra.upper), (rb.lower, rb.upper), "limited in one source only"))
        elif ra.lower is not None:
            err = float(np.max(np.abs(np.array([ra.lower - rb.lower, ra.upper - rb.upper], dtype=np.float64))))
            if not err <= range_tol:  # NaN propagates through np.max and disagrees
                out.append(Disagreement(name, "range", name_a, name_b, (ra.lower, ra.upper), (rb.lower, rb.upper), f"(max diff {err:.3g})"))
    return out


def check_agreement(scene: SceneGraph, paths: dict[str, str | Path], tol: Tolerance = Tolerance()) -> AgreementReport:
    """Read every exported file in ``paths`` ({"urdf": .., "mjcf": .., "usd": ..}) back and compare
    all pairs of sources, the scene graph included. A file that cannot be read is a disagreement
    of field "presence" for each of its joints (and is listed in ``skipped``)."""
    readers = {
        "urdf": lambda p: joints_from_urdf(p, scene),
        "mjcf": joints_from_mjcf,
        "usd": joints_from_usd,
    }
    report = AgreementReport([REFERENCE])
    report.records[REFERENCE] = joints_from_scene(scene)
    for fmt, path in paths.items():
        if fmt not in readers:
            raise ExportError(f"agreement: unknown format {fmt!r}, expected one of {listed(sorted(readers))}")
        try:
            report.records[fmt] = readers[fmt](path)
        except Exception as exc:
            report.skipped[fmt] = f"could not read {path}: {type(exc).__name__}: {exc}"
            report.records[fmt] = {}
        report.sources.append(fmt)
    for a, b in itertools.combinations(report.sources, 2):
        report.disagreements.extend(compare(report.records[a], report.records[b], a, b, tol))
    for d in report.disagreements:
        log.warning("agreement: %s", d)
    return report
