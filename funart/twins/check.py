"""Check a user's twin as given: MuJoCo sweeps on its own collision geometry, and its defects.

``check_twin(twin, config)``:

1. measures every source collision mesh against its convex hull (``funart.twins.convexity``);
2. builds the MuJoCo model through funart.export from the twin's own collision geometry, one
   geom per element (MuJoCo collides each mesh's convex hull, as it does with the user's file;
   hulls are not decimated: ``maxhullvert`` -1), or with ``redecompose`` from FunArt's CoACD
   decomposition of the visual meshes (what ``funart check`` does with FunArt's own scenes);
3. sweeps every joint with ``funart.sim_check`` (the sweeps, flags and confidence of FunArt's
   own scenes, so the verdicts mean the same) and keeps the worst penetration of each joint
   per partner body (``JointSweep.partners``);
4. names the defects of the model: a non-convex collision mesh whose convex hull another body
   penetrates (at rest, or where the sweep found that pair deepest) by more than the
   penetration tolerance, when most of that overlap lies in the cavity the hull fills: the
   deepest point of either shape inside the other (``overlap_depth``, the other taken as the
   hull MuJoCo collides) shrinks by more than half, and by more than the tolerance, when the
   mesh is taken as the solid it really bounds. When both meshes of a pair are non-convex, the
   one whose cavity holds the other is named; the other's own hull surplus shows once that is
   fixed. A non-convex mesh no penetration is blamed on is a warning (``nonconvex_collision``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import trimesh

from funart.export.collision import CollisionConfig, SceneCollision
from funart.export.names import body_name, hull_name
from funart.scene import BASE, SceneGraph
from funart.sim_check.runner import CheckConfig, SceneReport, check_scene
from funart.twins.convexity import Convexity, convexity, overlap_depth
from funart.twins.model import Twin, TwinWarning

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TwinCheckConfig:
    """Settings of a twin check (lengths m). ``check`` are the usual sweep settings; the room is
    never added (a twin brings its own surroundings, if any)."""

    check: CheckConfig = CheckConfig(include_room=False)
    concavity_threshold_m: float = CollisionConfig().threshold
    """a collision mesh whose hull fills a cavity deeper than this is non-convex"""
    redecompose: bool = False
    """collide FunArt's CoACD decomposition of the visual meshes instead of the source geometry"""
    collision: CollisionConfig = CollisionConfig()


@dataclass(frozen=True)
class Swallowed:
    """One body inside the hull of a non-convex mesh: what MuJoCo sees vs the mesh's real shape.

    joint / source_joint: the sweep that saw it (``obj/part``, the file's joint name); partner /
    partner_link: the other body (MuJoCo name / source link) and geom; state: "rest" or the joint
    value (rad or m) of the deepest overlap.
    """

    joint: str
    source_joint: str
    partner: str
    partner_link: str
    partner_geom: str
    state: str
    value: float
    hull_penetration_m: float
    """MuJoCo's penetration depth of the two hulls"""
    filled_overlap_m: float
    """deepest point of either inside the other, this mesh taken as its convex hull"""
    mesh_penetration_m: float
    """the same with this mesh's real shape"""

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Defect:
    """A defect of the user's model: a non-convex collision mesh whose hull swallows other bodies."""

    geom: str
    object: str
    body: str
    link: str
    mesh: str
    convexity: Convexity
    swallowed: tuple[Swallowed, ...]
    code: str = "nonconvex_collision"

    @property
    def worst(self) -> Swallowed:
        return max(self.swallowed, key=lambda s: s.hull_penetration_m)

    def message(self) -> str:
        c, w = self.convexity, self.worst
        empty = "" if c.empty_fraction is None else f", {100 * c.empty_fraction:.0f}% of its hull empty"
        where = "at rest" if w.state == "rest" else f"at joint {w.source_joint!r} = {w.value:.3g}"
        others = len({s.partner for s in self.swallowed}) - 1
        more = f" (and {others} more)" if others > 0 else ""
        return (f"link {self.link!r} collision mesh {self.mesh!r} is not convex (cavity {1000 * c.concavity_m:.0f} mm deep{empty}): "
                f"MuJoCo collides its convex hull, which swallows {w.partner_link!r}{more}: {1000 * w.hull_penetration_m:.1f} mm "
                f"penetration {where} (the hull overlaps it by {1000 * w.filled_overlap_m:.1f} mm, the mesh's real shape by "
                f"{1000 * w.mesh_penetration_m:.1f} mm)")

    def to_dict(self) -> dict:
        return {"code": self.code, "geom": self.geom, "object": self.object, "body": self.body, "link": self.link, "mesh": self.mesh,
                "convexity": self.convexity.to_dict(), "swallowed": [s.to_dict() for s in self.swallowed], "message": self.message()}


@dataclass
class TwinReport:
    """The result of ``check_twin``: the sweep report, the convexity of every source collision
    mesh (MuJoCo geom name -> Convexity), the defects and every named warning."""

    twin: Twin
    report: SceneReport
    convexity: dict[str, Convexity] = field(default_factory=dict)
    defects: list[Defect] = field(default_factory=list)
    warnings: list[TwinWarning] = field(default_factory=list)
    redecomposed: bool = False
    sim: object = None

    @property
    def ok(self) -> bool:
        return not self.defects

    def link_of_body(self, mujoco_body: str) -> str:
        return source_link(self.twin, mujoco_body)

    def joint_rows(self) -> list[dict]:
        """Per swept joint (parts', then jointed elements' with ``element`` true): its verdict and the worst penetration per partner body."""
        rows = []
        n_parts = len(self.report.joints)
        for i, js in enumerate([*self.report.joints, *self.report.fie_joints]):
            key = f"{js.object}/{js.part}"
            rows.append({
                "joint": key, "element": i >= n_parts, "source_joint": self.twin.joints.get(key), "flags": list(js.flags), "confidence": js.confidence,
                "range": [js.lower, js.upper], "free_range": list(js.free_range), "span": self.twin.spans.get(key),
                "partners": [{"partner": p.partner, "link": self.link_of_body(p.partner), "class": p.partner_class,
                              "rest_penetration_m": p.rest_m, "max_penetration_m": p.max_m, "at": p.value, "beyond_rest_m": p.excess_m,
                              "geom": p.geom, "partner_geom": p.partner_geom} for p in js.partners()],
            })
        return rows

    def to_dict(self) -> dict:
        geoms = []
        for name, g in self.twin.geometry.items():
            c = self.convexity.get(name)
            geoms.append({"geom": name, **g.meta(), "convexity": None if c is None else c.to_dict()})
        return {
            "schema": "funart.twin_check", "version": 1, "source": str(self.twin.path), "format": self.twin.format,
            "collision": "redecomposed" if self.redecomposed else "source", "ok": self.ok,
            "defects": [d.to_dict() for d in self.defects], "warnings": [w.to_dict() for w in self.warnings],
            "not_checked": dict(self.twin.not_checked), "spans": dict(self.twin.spans), "collision_geometry": geoms,
            "joints": self.joint_rows(),
        }


def source_link(twin: Twin, mujoco_body: str) -> str:
    """Source link of a MuJoCo body name (``{obj}__{body}``); the name itself if unknown."""
    for key, link in twin.links.items():
        obj, _, body = key.partition("/")
        if body_name(obj, body) == mujoco_body:
            return link
    return mujoco_body


def measure_convexity(twin: Twin, threshold_m: float) -> dict[str, Convexity]:
    """Convexity of every source collision mesh (primitives are convex and left out)."""
    return {name: convexity(g.mesh, threshold_m) for name, g in twin.geometry.items() if g.kind == "mesh"}


def _geom_index(collision: SceneCollision) -> dict[str, tuple[str, str, int]]:
    return {hull_name(o, b, i): (o, b, i) for (o, b), r in collision.items() for i in range(len(r.hulls))}


def _posed(scene: SceneGraph, collision: SceneCollision, where: tuple[str, str, int], joint: tuple[str, str], value: float) -> trimesh.Trimesh:
    """A collision piece in the world with ``joint`` = (obj, part) at ``value``, all else at rest."""
    obj_name, body, i = where
    obj = scene.object(obj_name)
    q = {joint[1]: value} if obj_name == joint[0] and value != 0.0 else {}
    T = obj.T_world_obj if body == BASE else obj.T_world_obj @ obj.T_obj_part(body, q)
    return collision.hulls(obj_name, body)[i].copy().apply_transform(T)


def find_defects(twin: Twin, report: SceneReport, convex: dict[str, Convexity], tol_m: float) -> list[Defect]:
    """Non-convex collision meshes whose hull another body penetrates beyond the real shape (module docstring)."""
    nonconvex = {g for g, c in convex.items() if c.nonconvex}
    index = _geom_index(twin.collision)
    found: dict[str, list[Swallowed]] = {}
    seen: set[tuple[str, str, str]] = set()
    for js in report.joints:  # a jointed element's geoms are the exporter's hulls of its faces, not the source's: no defect to name
        joint = (js.object, js.part)
        for pp in js.penetrations:
            for g_nc, g_other, other_body in ((pp.partner_geom, pp.geom, None), (pp.geom, pp.partner_geom, pp.partner)):
                if g_nc not in nonconvex or g_other not in index:
                    continue
                states = [("rest", 0.0, pp.rest_m)] if pp.rest_m > tol_m else []
                if pp.value != 0.0 and pp.max_m > pp.rest_m + tol_m:
                    states.append((f"{pp.value:.4g}", pp.value, pp.max_m))
                for state, value, hull_depth in states:
                    key = (g_nc, g_other, state)
                    if key in seen:
                        continue
                    seen.add(key)
                    mesh = _posed(twin.scene, twin.collision, index[g_nc], joint, value)
                    hull = _posed(twin.scene, twin.collision, index[g_other], joint, value).convex_hull
                    filled, real = overlap_depth(mesh.convex_hull, hull), overlap_depth(mesh, hull)
                    if filled - real > max(tol_m, 0.5 * filled):
                        o, b, _ = index[g_other]
                        partner = other_body or body_name(o, b)
                        key_joint = f"{js.object}/{js.part}"
                        found.setdefault(g_nc, []).append(Swallowed(key_joint, twin.joints.get(key_joint, key_joint), partner,
                                                                    source_link(twin, body_name(o, b)), g_other, state, value, hull_depth, filled, real))
    out = []
    for g, items in found.items():
        o, b, _ = index[g]
        src = twin.geometry[g]
        items.sort(key=lambda s: -s.hull_penetration_m)
        out.append(Defect(g, o, b, src.link, src.label, convex[g], tuple(items)))
    return sorted(out, key=lambda d: -d.worst.hull_penetration_m)


def build_twin_sim(twin: Twin, collision: SceneCollision, config: CheckConfig, obstacles: tuple = (), as_given: bool = True):
    """The SimModel of a twin: every collision piece one geom, hulls not decimated when ``as_given``."""
    from funart.export.mjcf import MjcfOptions, build_mjspec
    from funart.sim_check.model import SimModel

    # the sweeps are kinematic: mass properties of open or flat source meshes (numpy warnings) do not matter
    with np.errstate(divide="ignore", invalid="ignore"):
        spec = build_mjspec(twin.scene, collision, options=MjcfOptions(include_room=config.include_room, max_hull_vertices=-1 if as_given else 64))
    return SimModel(spec, config.sweep.probe_m, tuple(obstacles))


def twin_collision(twin: Twin, config: TwinCheckConfig, cache_dir=None, progress: bool = False) -> SceneCollision:
    """The collision geometry a check uses: the twin's own, or FunArt's decomposition (``redecompose``)."""
    if not config.redecompose:
        return twin.collision
    from funart.export.collision import decompose_scene

    return decompose_scene(twin.scene, config.collision, cache_dir=cache_dir, progress=progress)


def check_twin(twin: Twin, config: TwinCheckConfig = TwinCheckConfig(), obstacles: tuple = (), cache_dir=None, progress: bool = False) -> TwinReport:
    """Sweep every joint of a twin on its own collision geometry and name its defects (module docstring)."""
    t0 = time.perf_counter()
    convex = measure_convexity(twin, config.concavity_threshold_m)
    t1 = time.perf_counter()
    collision = twin_collision(twin, config, cache_dir, progress)
    t2 = time.perf_counter()
    sim = build_twin_sim(twin, collision, config.check, obstacles, as_given=not config.redecompose)
    t3 = time.perf_counter()
    report = check_scene(twin.scene, collision, config.check, sim=sim, progress=progress)
    report.timings.update(convexity_s=t1 - t0, collision_s=t2 - t1, build_s=t3 - t2, check_s=time.perf_counter() - t3)
    for o in report.objects:
        for key, why in twin.not_checked.items():
            obj, _, part = key.partition("/")
            if obj == o.name:
                o.skipped.setdefault(part, f"not checked: {why}")
    t4 = time.perf_counter()
    defects = [] if config.redecompose else find_defects(twin, report, convex, config.check.sweep.penetration_tol_m)
    report.timings["defects_s"] = time.perf_counter() - t4
    warnings = list(twin.warnings)
    flagged = {d.geom for d in defects}
    for g, c in sorted(convex.items(), key=lambda kv: -kv[1].concavity_m):  # deepest cavities first
        if c.nonconvex and g not in flagged:
            src = twin.geometry[g]
            empty = "" if c.empty_fraction is None else f", {100 * c.empty_fraction:.0f}% of its hull empty"
            tail = ("checked with FunArt's decomposition instead (--redecompose)" if config.redecompose
                    else "no penetration in the swept ranges lies mostly in its filled cavity")
            warnings.append(TwinWarning("nonconvex_collision", f"link {src.link!r} collision mesh {src.label!r}",
                                        f"not convex (cavity {1000 * c.concavity_m:.0f} mm deep{empty}): MuJoCo collides its convex hull; {tail}"))
    report.warnings.extend(str(w) for w in warnings)
    report.warnings.extend(f"defect: {d.message()}" for d in defects)
    log.info("twin %s: %d joints swept, %d defects, %d warnings", twin.path.name, len(report.joints), len(defects), len(warnings))
    return TwinReport(twin, report, convex, defects, warnings, config.redecompose, sim)


def _mm(x: float) -> str:
    return f"{1000 * x:.1f}"


def twin_markdown(tr: TwinReport) -> str:
    """The summary section about the user's model: defects, warnings, penetration per partner."""
    t = tr.twin
    n_mesh = sum(1 for g in t.geometry.values() if g.kind == "mesh")
    lines = ["", f"## Your model: {t.path.name} ({t.format})", "",
             f"Collision geometry: {'FunArt CoACD decomposition of the visual meshes (--redecompose)' if tr.redecomposed else 'as given'} "
             f"({len(t.geometry)} source elements, {n_mesh} meshes, {sum(c.nonconvex for c in tr.convexity.values())} not convex).", ""]
    if tr.defects:
        lines += ["### Defects", ""] + [f"- {d.message()}" for d in tr.defects] + [""]
    if tr.warnings:
        lines += ["### Warnings", ""] + [f"- {w}" for w in tr.warnings] + [""]
    if t.not_checked:
        lines += ["### Not checked", ""] + [f"- {k} (joint {t.joints.get(k)!r}): {v}" for k, v in t.not_checked.items()] + [""]
    rows = [(r, p) for r in tr.joint_rows() for p in r["partners"]]
    if rows:
        lines += ["### Worst penetration per joint and partner", "",
                  "| joint | partner | at rest (mm) | deepest (mm) | at | beyond rest (mm) |", "|---|---|---|---|---|---|"]
        for r, p in rows:
            lines.append(f"| {r['source_joint'] or r['joint']} | {p['link']} ({p['class']}) | {_mm(p['rest_penetration_m'])} | "
                         f"{_mm(p['max_penetration_m'])} | {p['at']:.3g} | {_mm(p['beyond_rest_m'])} |")
        lines.append("")
    return "\n".join(lines)


def penetration_by_partner(tr: TwinReport) -> dict[str, dict[str, float]]:
    """``"obj/part"`` -> {partner source link: deepest penetration (m)} (a compact view for scripts)."""
    out: dict[str, dict[str, float]] = {}
    for r in tr.joint_rows():
        out[r["joint"]] = {p["link"]: float(np.round(p["max_penetration_m"], 6)) for p in r["partners"]}
    return out
