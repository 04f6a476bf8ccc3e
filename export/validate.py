"""Validators of exported files: the standard tools plus the checks none of them make.

URDF: XML parse, yourdfpy ``validate()`` and ``validate_filenames()``, ``check_urdf``
(liburdfdom-tools; skipped when absent), MuJoCo compile (``MjModel.from_xml_path``).
MJCF: MuJoCo compile. USD: every registered ``UsdValidation`` validator (incl. usdPhysics),
``UsdUtils.ComplianceChecker`` where the installed usd-core still has it (26.x removed it in
favour of UsdValidation: reported as skipped), UsdPhysics parsing (``LoadUsdPhysicsFromRange``).

Our own checks, in every format where they apply: ``limits`` (lower <= upper, finite),
``axis`` (unit length), ``mass`` (> 0, finite), ``inertia`` (positive, triangle inequality),
``hulls`` (every collision mesh convex, closed, non-degenerate, one piece), ``collision`` (every
body with mass has collision geometry, ``funart.export.collision_checks``), ``colliders`` (USD:
no triangle-mesh collider, approximation "none", on a moving body), ``joint_frames`` (USD: both
joint frames coincide in world space at rest), ``stage`` (USD: Z up, metres, kilograms).
Each validator returns a :class:`ValidationReport` listing passed, skipped and failed checks.
"""

from __future__ import annotations

import logging
import math
import shutil
import subprocess
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

from funart.export import collision_checks
from funart.export.hull_check import hull_problem
from funart.geometry import matrix_from_quat

log = logging.getLogger(__name__)

Severity = Literal["error", "warning"]
AXIS_TOL = 1e-6
FRAME_TOL_M = 1e-5
FRAME_TOL_RAD = 1e-4


@dataclass(frozen=True)
class Issue:
    """One failed check: which check, where (joint / link / prim / file), what is wrong."""

    check: str
    message: str
    where: str = ""
    severity: Severity = "error"


@dataclass
class ValidationReport:
    """Result of validating one exported file."""

    format: str
    path: str
    passed: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    issues: list[Issue] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not any(i.severity == "error" for i in self.issues)

    def failed(self, check: str) -> list[Issue]:
        return [i for i in self.issues if i.check == check]

    def to_dict(self) -> dict:
        return {"format": self.format, "path": self.path, "ok": self.ok, "passed": self.passed, "skipped": self.skipped,
                "issues": [asdict(i) for i in self.issues]}

    def run(self, check: str, fn: Callable[[], list[Issue] | None]) -> None:
        """Run one check; an exception inside it becomes an issue of that check."""
        try:
            issues = fn() or []
        except _Skip as skip:
            self.skipped[check] = str(skip)
            return
        except Exception as exc:  # a crashing validator is a failed check, not a crash of the report
            issues = [Issue(check, f"{type(exc).__name__}: {exc}")]
        self.issues.extend(issues)
        if not any(i.severity == "error" for i in issues):
            self.passed.append(check)


class _Skip(Exception):
    """Raised inside a check that cannot run here (tool not installed)."""


# ------------------------------------------------------------------------------------------------
# shared numeric checks
# ------------------------------------------------------------------------------------------------
def check_limits(where: str, lower: float | None, upper: float | None, check: str = "limits") -> list[Issue]:
    if lower is None and upper is None:
        return []
    if lower is None or upper is None or not (math.isfinite(lower) and math.isfinite(upper)):
        return [Issue(check, f"limits must be two finite numbers, got lower={lower!r} upper={upper!r}", where)]
    if lower > upper:
        return [Issue(check, f"lower limit {lower:g} > upper limit {upper:g}", where)]
    return []


def check_axis(where: str, axis, check: str = "axis") -> list[Issue]:
    a = np.asarray(axis, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        return [Issue(check, f"axis must be 3 finite numbers, got {axis!r}", where)]
    n = float(np.linalg.norm(a))
    if abs(n - 1.0) > AXIS_TOL:
        return [Issue(check, f"axis {a.tolist()} has length {n:.6g}, expected a unit vector", where)]
    return []


def check_mass(where: str, mass: float, inertia: np.ndarray | None = None) -> list[Issue]:
    if not (math.isfinite(mass) and mass > 0):
        return [Issue("mass", f"mass must be positive and finite, got {mass!r}", where)]
    if inertia is None:
        return []
    w = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    if not np.all(np.isfinite(w)) or w.min() <= 0:
        return [Issue("inertia", f"inertia must be positive definite, principal moments {w.tolist()}", where)]
    a, b, c = np.sort(w)
    if a + b < c * (1 - 1e-6):
        return [Issue("inertia", f"principal moments {w.tolist()} violate the triangle inequality", where)]
    return []


def check_hull(where: str, mesh: trimesh.Trimesh) -> list[Issue]:
    """A collision piece must be one closed convex volume of some thickness (``hull_check``)."""
    problem = hull_problem(mesh)
    return [] if problem is None else [Issue("hulls", problem, where)]


def _load_obj(path: Path) -> trimesh.Trimesh:
    return trimesh.load(path, force="mesh", process=False)


# ------------------------------------------------------------------------------------------------
# URDF
# ------------------------------------------------------------------------------------------------
def _floats(text: str | None, n: int | None = None) -> list[float]:
    values = [float(v) for v in (text or "").split()]
    if n is not None and len(values) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return values


def _urdf_own_checks(root: ET.Element, folder: Path) -> dict[str, list[Issue]]:
    out: dict[str, list[Issue]] = {"limits": [], "axis": [], "mass": [], "hulls": []}
    for joint in root.iter("joint"):
        name, jtype = joint.get("name", "?"), joint.get("type", "")
        limit = joint.find("limit")
        if jtype in ("revolute", "prismatic"):
            if limit is None:
                out["limits"].append(Issue("limits", f"{jtype} joint without <limit>", name))
            else:
                lo, hi = (float(limit.get(k, "nan")) for k in ("lower", "upper"))
                out["limits"].extend(check_limits(name, lo, hi))
                for k in ("effort", "velocity"):
                    v = float(limit.get(k, "nan"))
                    if not (math.isfinite(v) and v > 0):
                        out["limits"].append(Issue("limits", f"<limit {k}> must be positive, got {limit.get(k)!r}", name))
        if jtype in ("revolute", "prismatic", "continuous"):
            axis = joint.find("axis")
            out["axis"].extend(check_axis(name, _floats(axis.get("xyz") if axis is not None else "1 0 0")))
    for link in root.iter("link"):
        name = link.get("name", "?")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass = float(inertial.find("mass").get("value", "nan"))
        I = inertial.find("inertia")
        g = {k: float(I.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
        out["mass"].extend(check_mass(name, mass, tensor))
        for col in link.iter("collision"):
            mesh = col.find("geometry/mesh")
            if mesh is None:
                continue
            path = folder / mesh.get("filename", "")
            where = f"{name}:{mesh.get('filename')}"
            if not path.is_file():
                out["hulls"].append(Issue("hulls", "collision mesh file not found", where))
                continue
            out["hulls"].extend(check_hull(where, _load_obj(path)))
    return out


def validate_urdf(path: str | Path, check_urdf_bin: str | None = "check_urdf") -> ValidationReport:
    """Validate one URDF file (see the module docstring)."""
    path = Path(path)
    report = ValidationReport("urdf", str(path))
    holder: dict = {}

    def parse():
        holder["root"] = ET.parse(path).getroot()

    report.run("xml", parse)
    if "root" not in holder:
        return report

    def yourdfpy_validate():
        import yourdfpy

        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
        holder["urdf"] = urdf
        errors: list = []
        urdf.validate(validation_fn=lambda errs: errors.extend(errs) or not errs)
        return [Issue("yourdfpy.validate", str(e)) for e in errors]

    def yourdfpy_filenames():
        if "urdf" not in holder:
            raise _Skip("yourdfpy could not load the file")
        return [] if holder["urdf"].validate_filenames() else [Issue("yourdfpy.filenames", "a mesh filename does not resolve to a file")]

    def check_urdf():
        exe = shutil.which(check_urdf_bin) if check_urdf_bin else None
        if exe is None:
            raise _Skip(f"{check_urdf_bin!r} not installed (Debian: liburdfdom-tools)")
        proc = subprocess.run([exe, str(path)], capture_output=True, text=True, timeout=60)
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            return [Issue("check_urdf", f"exit code {proc.returncode}: {' | '.join(tail)}")]
        return []

    def mujoco_compile():
        import mujoco

        mujoco.MjModel.from_xml_path(str(path))

    report.run("yourdfpy.validate", yourdfpy_validate)
    report.run("yourdfpy.filenames", yourdfpy_filenames)
    report.run("check_urdf", check_urdf)
    report.run("mujoco.compile", mujoco_compile)
    own = _urdf_own_checks(holder["root"], path.parent)
    for check, issues in own.items():
        report.run(check, lambda issues=issues: issues)
    report.run("collision", lambda: _issues(collision_checks.urdf_links_without_collision(holder["root"])))
    return report


def _issues(found: list[tuple[str, str]]) -> list[Issue]:
    return [Issue("collision", message, where) for where, message in found]


# ------------------------------------------------------------------------------------------------
# MJCF
# ------------------------------------------------------------------------------------------------
def validate_mjcf(path: str | Path) -> ValidationReport:
    """Validate one MJCF file: MuJoCo compile, and limits / axis / mass / hulls / welded bases."""
    path = Path(path)
    report = ValidationReport("mjcf", str(path))
    holder: dict = {}

    def compile_():
        import mujoco

        holder["model"] = mujoco.MjModel.from_xml_path(str(path))

    report.run("mujoco.compile", compile_)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        report.issues.append(Issue("xml", str(exc)))
        return report

    def axes():
        return [i for j in root.iter("joint") for i in check_axis(j.get("name", "?"), _floats(j.get("axis", "0 0 1")))]

    def limits():
        out = []
        for j in root.iter("joint"):
            if j.get("range") is not None:
                lo, hi = _floats(j.get("range"), 2)
                out.extend(check_limits(j.get("name", "?"), lo, hi))
        return out

    def masses():
        if "model" not in holder:
            raise _Skip("the model does not compile")
        m = holder["model"]
        out = []
        for b in range(1, m.nbody):
            moving = m.body_weldid[b] != 0
            if moving or m.body_mass[b] > 0:
                I = np.diag(m.body_inertia[b])
                out.extend(check_mass(m.body(b).name, float(m.body_mass[b]), I))
        return out

    def hulls():
        meshdir = path.parent / (root.find("compiler").get("meshdir", "") if root.find("compiler") is not None else "")
        out = []
        collision_meshes = {g.get("mesh") for g in root.iter("geom") if g.get("type") == "mesh" and g.get("contype", "1") != "0"}
        for m in root.iter("mesh"):
            if m.get("name") in collision_meshes and m.get("file"):
                out.extend(check_hull(m.get("name"), _load_obj(meshdir / m.get("file"))))
        return out

    def welded():
        out = []
        for body in root.find("worldbody").findall("body"):
            if body.get("name", "").endswith("__base") and (body.find("joint") is not None or body.find("freejoint") is not None):
                out.append(Issue("welded_base", "the base must be welded to the world (no joint)", body.get("name")))
        return out

    report.run("axis", axes)
    report.run("limits", limits)
    report.run("mass", masses)
    def collision():
        if "model" not in holder:
            raise _Skip("the model does not compile")
        return _issues(collision_checks.mjcf_bodies_without_collision(holder["model"]))

    report.run("hulls", hulls)
    report.run("collision", collision)
    report.run("welded_base", welded)
    return report


# ------------------------------------------------------------------------------------------------
# USD
# ------------------------------------------------------------------------------------------------
def load_usd_physics(stage) -> dict:
    """UsdPhysics parsing of the whole stage: {ObjectType: (paths, descs)}."""
    from pxr import UsdPhysics

    fn = getattr(UsdPhysics, "UsdPhysicsLoadStageFromPrimRange", None) or UsdPhysics.LoadUsdPhysicsFromRange
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            return fn(stage, ["/"])
        except TypeError:
            return UsdPhysics.LoadUsdPhysicsFromRange(stage, ["/"])


def quat_from_gf(q) -> np.ndarray:
    """(4,) float64 (w, x, y, z) of a USD ``Gf.Quat*`` (real part first, as funart.geometry)."""
    im = q.GetImaginary()
    return np.array([q.GetReal(), im[0], im[1], im[2]], dtype=np.float64)


def joint_world_frames(stage, joint_prim) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(4, 4) world frames of a joint's frame 0 (in body0) and frame 1 (in body1); a missing body
    means the world. None where a target does not exist."""
    from pxr import Usd, UsdGeom, UsdPhysics

    joint = UsdPhysics.Joint(joint_prim)
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    frames = []
    for rel, pos_attr, rot_attr in (
        (joint.GetBody0Rel(), joint.GetLocalPos0Attr(), joint.GetLocalRot0Attr()),
        (joint.GetBody1Rel(), joint.GetLocalPos1Attr(), joint.GetLocalRot1Attr()),
    ):
        targets = rel.GetTargets()
        if targets:
            prim = stage.GetPrimAtPath(targets[0])
            if not prim.IsValid():
                frames.append(None)
                continue
            T_world_body = np.array(cache.GetLocalToWorldTransform(prim), dtype=np.float64).T
            # drop scale so localPos is read in the body's rigid frame (we author no scale)
            T_world_body[:3, :3] /= np.linalg.norm(T_world_body[:3, :3], axis=0)
        else:
            T_world_body = np.eye(4)
        local = np.eye(4)
        pos = pos_attr.Get()
        rot = rot_attr.Get()
        if pos is not None:
            local[:3, 3] = np.array(pos, dtype=np.float64)
        if rot is not None:
            local[:3, :3] = matrix_from_quat(quat_from_gf(rot))
        frames.append(T_world_body @ local)
    return frames[0], frames[1]


def _rotation_angle(R: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


def validate_usd(path: str | Path) -> ValidationReport:
    """Validate one USD stage (see the module docstring)."""
    path = Path(path)
    report = ValidationReport("usd", str(path))
    from pxr import Usd, UsdGeom, UsdPhysics

    holder: dict = {}

    def open_():
        stage = Usd.Stage.Open(str(path))
        if stage is None:
            return [Issue("open", "usd-core could not open the file")]
        holder["stage"] = stage
        return []

    report.run("open", open_)
    stage = holder.get("stage")
    if stage is None:
        return report

    def usd_validation():
        from pxr import UsdValidation

        reg = UsdValidation.ValidationRegistry()
        ctx = UsdValidation.ValidationContext(reg.GetOrLoadAllValidators())
        out = []
        for err in ctx.Validate(stage):
            if err.HasNoError():
                continue
            sev: Severity = "error" if err.GetType() == UsdValidation.ValidationErrorType.Error else "warning"
            sites = [str(s.GetPrim().GetPath()) for s in err.GetSites() if s.IsPrim()]
            out.append(Issue("UsdValidation", f"{err.GetValidator().GetMetadata().name}: {err.GetMessage()}", ",".join(sites), sev))
        return out

    def compliance():
        from pxr import UsdUtils

        checker_cls = getattr(UsdUtils, "ComplianceChecker", None)
        if checker_cls is None:
            try:
                from pxr.UsdUtils.complianceChecker import ComplianceChecker as checker_cls  # type: ignore
            except ImportError:
                raise _Skip("UsdUtils.ComplianceChecker is not in this usd-core (replaced by UsdValidation)") from None
        checker = checker_cls()
        checker.CheckCompliance(str(path))
        return [Issue("ComplianceChecker", msg) for msg in checker.GetErrors()] + [
            Issue("ComplianceChecker", msg, severity="warning") for msg in checker.GetFailedChecks()
        ]

    def physics_parse():
        parsed = load_usd_physics(stage)
        holder["physics"] = parsed
        out = []
        for kind, (paths, descs) in parsed.items():
            for p, d in zip(paths, descs):
                if not d.isValid:
                    out.append(Issue("UsdPhysics.parse", f"{kind.name} description is invalid", str(p)))
        return out

    def stage_meta():
        out = []
        if UsdGeom.GetStageUpAxis(stage) != UsdGeom.Tokens.z:
            out.append(Issue("stage", f"upAxis is {UsdGeom.GetStageUpAxis(stage)!r}, expected 'Z'"))
        if abs(UsdGeom.GetStageMetersPerUnit(stage) - 1.0) > 1e-12:
            out.append(Issue("stage", f"metersPerUnit is {UsdGeom.GetStageMetersPerUnit(stage)}, expected 1"))
        if abs(UsdPhysics.GetStageKilogramsPerUnit(stage) - 1.0) > 1e-12:
            out.append(Issue("stage", f"kilogramsPerUnit is {UsdPhysics.GetStageKilogramsPerUnit(stage)}, expected 1"))
        return out

    joints = [p for p in stage.Traverse() if p.IsA(UsdPhysics.Joint)]
    bodies = [p for p in stage.Traverse() if p.HasAPI(UsdPhysics.RigidBodyAPI)]
    moving = _moving_bodies(stage, joints)

    def limits():
        out = []
        for p in joints:
            if p.IsA(UsdPhysics.RevoluteJoint) or p.IsA(UsdPhysics.PrismaticJoint):
                lo_attr, hi_attr = p.GetAttribute("physics:lowerLimit"), p.GetAttribute("physics:upperLimit")
                lo = lo_attr.Get() if lo_attr.HasAuthoredValue() else None
                hi = hi_attr.Get() if hi_attr.HasAuthoredValue() else None
                if (lo is None) != (hi is None):
                    out.append(Issue("limits", f"only one limit authored (lower={lo!r}, upper={hi!r})", str(p.GetPath())))
                elif lo is not None:
                    out.extend(check_limits(str(p.GetPath()), float(lo), float(hi)))
        return out

    def frames():
        out = []
        for p in joints:
            f0, f1 = joint_world_frames(stage, p)
            if f0 is None or f1 is None:
                out.append(Issue("joint_frames", "a body relationship points to a missing prim", str(p.GetPath())))
                continue
            dpos = float(np.linalg.norm(f0[:3, 3] - f1[:3, 3]))
            dang = _rotation_angle(f0[:3, :3].T @ f1[:3, :3])
            if dpos > FRAME_TOL_M or dang > FRAME_TOL_RAD:
                out.append(Issue("joint_frames", f"joint frames do not coincide at rest: {dpos:.3g} m apart, {np.degrees(dang):.3g} deg", str(p.GetPath())))
        return out

    def axes():
        out = []
        for p in joints:
            for attr in ("physics:localRot0", "physics:localRot1"):
                q = p.GetAttribute(attr).Get()
                if q is not None:
                    n = float(np.linalg.norm(quat_from_gf(q)))
                    if abs(n - 1.0) > 1e-5:
                        out.append(Issue("axis", f"{attr} is not a unit quaternion (norm {n:.6g})", str(p.GetPath())))
        return out

    def masses():
        out = []
        for b in bodies:
            api = UsdPhysics.MassAPI(b)
            mass = api.GetMassAttr().Get() if b.HasAPI(UsdPhysics.MassAPI) else None
            if mass is None:
                out.append(Issue("mass", "rigid body without an authored mass", str(b.GetPath())))
                continue
            diag = api.GetDiagonalInertiaAttr().Get()
            I = None if diag is None or not any(diag) else np.diag(np.array(diag, dtype=np.float64))
            out.extend(check_mass(str(b.GetPath()), float(mass), I))
        return out

    def colliders():
        out = []
        for prim in stage.Traverse():
            if not prim.HasAPI(UsdPhysics.CollisionAPI) or not prim.IsA(UsdGeom.Mesh):
                continue
            body = _owning_body(prim)
            approx = UsdPhysics.MeshCollisionAPI(prim).GetApproximationAttr().Get() if prim.HasAPI(UsdPhysics.MeshCollisionAPI) else None
            if body is not None and str(body.GetPath()) in moving and approx in (None, "none"):
                out.append(Issue("colliders", "triangle-mesh collider (approximation 'none') on a moving body", str(prim.GetPath())))
        return out

    def hulls():
        out = []
        for prim in stage.Traverse():
            if not (prim.HasAPI(UsdPhysics.CollisionAPI) and prim.IsA(UsdGeom.Mesh) and prim.HasAPI(UsdPhysics.MeshCollisionAPI)):
                continue
            if UsdPhysics.MeshCollisionAPI(prim).GetApproximationAttr().Get() != "convexHull":
                continue
            mesh = UsdGeom.Mesh(prim)
            if not mesh.GetExtentAttr().HasAuthoredValue():
                out.append(Issue("hulls", "collider without an authored extent", str(prim.GetPath())))
            out.extend(check_hull(str(prim.GetPath()), _usd_trimesh(mesh)))
        return out

    report.run("UsdValidation", usd_validation)
    report.run("ComplianceChecker", compliance)
    report.run("UsdPhysics.parse", physics_parse)
    report.run("stage", stage_meta)
    report.run("limits", limits)
    report.run("joint_frames", frames)
    report.run("axis", axes)
    report.run("mass", masses)
    report.run("colliders", colliders)
    report.run("hulls", hulls)
    report.run("collision", lambda: _issues(collision_checks.usd_bodies_without_collision(stage)))
    return report


def _usd_trimesh(mesh) -> trimesh.Trimesh:
    points = np.array(mesh.GetPointsAttr().Get(), dtype=np.float64)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get(), dtype=np.int64)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64)
    faces = []
    start = 0
    for c in counts:  # fan-triangulate polygons
        poly = indices[start : start + c]
        faces.extend([poly[0], poly[k], poly[k + 1]] for k in range(1, c - 1))
        start += c
    return trimesh.Trimesh(points, np.array(faces, dtype=np.int64).reshape(-1, 3), process=False)


def _owning_body(prim):
    from pxr import UsdPhysics

    while prim and prim.IsValid() and not prim.IsPseudoRoot():
        if prim.HasAPI(UsdPhysics.RigidBodyAPI):
            return prim
        prim = prim.GetParent()
    return None


def _moving_bodies(stage, joints) -> set[str]:
    """Paths of rigid bodies that are body1 of a non-fixed joint (moving relative to their parent)."""
    from pxr import UsdPhysics

    out = set()
    for p in joints:
        if p.IsA(UsdPhysics.FixedJoint):
            continue
        for t in UsdPhysics.Joint(p).GetBody1Rel().GetTargets():
            out.add(str(t))
    return out


VALIDATORS: dict[str, Callable[[Path], ValidationReport]] = {"urdf": validate_urdf, "mjcf": validate_mjcf, "usd": validate_usd}
