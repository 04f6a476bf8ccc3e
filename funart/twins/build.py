"""A read source file -> a ``Twin``: FunArt objects, the source collision geometry, named warnings.

One object per body that a scene-like root holds by a fixed joint (``split_models``), else one per
``SourceModel``; its frame is the root link's frame at rest (when that frame's z is
the world's up; else the world's axes at the root's origin, e.g. a Y-up USD stage's root body,
since object frames are Z up: ../shared/CONVENTIONS.md). Every other link is a
body (a ``Part``) with the joint that carries it, except links that are functional elements:
a link whose name (or joint's name) says handle / knob / button / switch and that is *fixed* to
its parent becomes a FIE of its parent (its visual faces, its collision geometry on the
parent's body); so does a visual element named that way (PartNet-Mobility's ``handle-51``).
A leaf link named that way on a revolute, continuous or prismatic joint (a knob, button, switch or
lever handle; also FunArt's own ``{obj}__{fie}`` links) is a *jointed* FIE of its parent, as
../shared/CONVENTIONS.md has it (an element is never a movable part): its visual faces are the
element's region of the owner's mesh, its joint is stored on the element, and its own collision
geometry stays with the owner's at rest; the check sweeps it as every jointed FIE
(``funart.sim_check.fies``: the element's body is the exporter's hull of its faces, and the owner's
geoms that wrap or seat it at rest are no obstacle of its turn or press). Other part
labels come from the names (drawer, door, sliding_door when it slides, lid, flap, window,
seat), else "other". Names are made valid (``sanitize_name``); FunArt's own ``{obj}__{body}``
link names come back as object ``obj`` and part ``body``.

Joints (never clamped silently; each case is a named warning, ``Twin.spans`` / ``not_checked``):

- revolute without limits: a continuous joint, swept over a full turn [-pi, pi];
- prismatic without limits: swept over [-L, L], L = the moving bodies' collision (else visual)
  extent along the axis: a drawer can at most come out by its own depth;
- a range that is a single value (a URDF ``<limit>`` without lower / upper is [0, 0]): the part
  cannot move; it is kept fixed and reported "not checked";
- a range that does not contain the rest pose: swept over [min(lower, 0), max(upper, 0)];
- floating, planar, ball joints and the like: kept fixed, "not checked".

Limits that do not fit the object are named ``limit_unit`` and checked as given: a revolute range
over ``MAX_TURNS`` turns (degrees read as radians), a prismatic travel over ``TRAVEL_RATIO`` times the
object's largest extent (millimetres read as metres).

Flat collision meshes (thinner than ``FLAT_FRACTION`` of ``CollisionConfig.min_thickness_m``: MuJoCo's
compiler refuses a coplanar one, and a sweep's contacts do not resolve a thinner plate) are checked
as their hull thickened to that thickness, or left out when they are needles (``flat_collision``);
FunArt's own exports thicken flat hulls to exactly that thickness, which writing and reading them
shaves by a few micrometres, hence the fraction. Units: a mesh whose extent exceeds ``MAX_EXTENT_M``, or ``JOINT_RATIO`` times the spread of the
joint geometry (joint origins, prismatic travel), or differs from the median element of its
object by ``ELEMENT_RATIO``, is reported as ``mesh_unit`` with the likely unit (mm, cm, inch);
it is checked as given.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import trimesh

from funart.errors import TwinFormatError, listed
from funart.export.collision import CollisionConfig, CollisionResult, SceneCollision, clean_hull, decompose_mesh
from funart.export.names import hull_name
from funart.scene import BASE, ArticulatedObject, FunctionalElement, Joint, Part, SceneGraph, sanitize_name
from funart.twins.model import SourceFile, SourceGeometry, SourceJoint, SourceModel, Twin, TwinWarning

MAX_EXTENT_M = 30.0
JOINT_RATIO = 50.0
ELEMENT_RATIO = 100.0
UNIT_FACTORS = {"millimetres": 1000.0, "centimetres": 100.0, "inches": 1 / 0.0254, "decimetres": 10.0}
DECOMPOSED_APPROXIMATIONS = ("convexDecomposition", "sdf")
FLAT_FRACTION = 0.9
TRAVEL_RATIO = 10.0
MAX_TURNS = 2  # robot wrists legitimately turn [-2 pi, 2 pi] (Universal Robots)
_FIE_RE = re.compile(r"(handle|knob|button|switch)", re.IGNORECASE)
_LABEL_WORDS = ("drawer", "door", "lid", "flap", "window", "seat", "knob", "button", "switch")
SWEPT = ("revolute", "continuous", "prismatic")


def fie_label(*names: str) -> str | None:
    for n in names:
        m = _FIE_RE.search(n or "")
        if m:
            return m.group(1).lower()
    return None


def part_label(names: tuple[str, ...], joint_type: str) -> str:
    """The label of a moving link from its names; an element's word wins (``door0_handle`` on
    its own joint is a lever handle, not a door: "other")."""
    element = fie_label(*names)
    if element is not None:
        return "other" if element == "handle" else element
    text = " ".join(n.lower() for n in names if n)
    for word in _LABEL_WORDS:
        if word in text:
            return "sliding_door" if word == "door" and joint_type == "prismatic" else word
    return "other"


class _Names:
    """Unique valid names; FunArt's ``{obj}__`` prefix stripped from link names."""

    def __init__(self, taken: set[str] | None = None):
        self.taken = set(taken or ())

    def unique(self, text: str) -> str:
        base = sanitize_name(text)
        name, k = base, 2
        while name in self.taken or name == BASE:
            name, k = f"{base}_{k}", k + 1
        self.taken.add(name)
        return name


def _object_and_prefix(model: SourceModel) -> tuple[str, str]:
    """(object name text, link-name prefix to strip): FunArt exports name the root ``{obj}__base``."""
    root = model.root
    if root.endswith("__base") and len(root) > len("__base"):
        prefix = root[: -len("base")]
        if all(n.startswith(prefix) for n in model.links):
            return root[: -len("__base")], prefix
    return model.name, ""


def flat_outline(points: np.ndarray) -> tuple[float, np.ndarray]:
    """(thinnest principal extent m, the points of the outline) of (N, 3) points: the outline is
    the 2-D convex hull in the two widest principal directions (all points when that fails), so a
    flat mesh of many vertices hands few points to ``clean_hull``."""
    from scipy.spatial import ConvexHull

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    c = p - p.mean(0)
    _, vecs = np.linalg.eigh(c.T @ c)  # ascending: vecs[:, 0] is the thinnest direction
    proj = c @ vecs
    thin = float(np.ptp(proj[:, 0]))
    try:
        outline = p[ConvexHull(proj[:, 1:]).vertices]
    except Exception:  # collinear or too few points: clean_hull drops or keeps them
        outline = p
    return thin, outline


def _concat(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh | None:
    meshes = [m for m in meshes if m is not None and len(m.faces)]
    if not meshes:
        return None
    return meshes[0].copy() if len(meshes) == 1 else trimesh.util.concatenate(meshes)


def likely_unit(ratio: float) -> tuple[str, float] | None:
    """(unit name, units per metre) of UNIT_FACTORS within 3x of ``ratio``, else None."""
    best = min(UNIT_FACTORS.items(), key=lambda kv: abs(math.log(ratio / kv[1])))
    return best if abs(math.log(ratio / best[1])) < math.log(3.0) else None


def _unit_guess(ratio: float) -> str:
    unit = likely_unit(ratio)
    if unit is not None:
        f = 1 / unit[1]
        return f"probably in {unit[0]} (a URDF <mesh scale=\"{f:.4g} {f:.4g} {f:.4g}\"> would fix it)"
    return "in an unexpected unit or scale"


def unit_warnings(elements: list[SourceGeometry], joint_points: np.ndarray, travel_m: float, where: str) -> list[TwinWarning]:
    """``mesh_unit`` warnings for meshes whose size does not fit the object (module docstring).

    elements: the object's geometry (object frame); joint_points: (J, 3) joint origins and the
    object origin; travel_m: the largest prismatic limit (m).
    """
    extents = np.array([float(np.ptp(g.mesh.vertices, axis=0).max()) for g in elements])
    spread = max(float(np.ptp(joint_points, axis=0).max()) if len(joint_points) > 1 else 0.0, travel_m)
    ref = spread if spread > 0.01 else None
    out, seen = [], set()
    for g, e in zip(elements, extents):
        if g.kind != "mesh" or g.label in seen:
            continue
        others = extents[[o.label != g.label for o in elements]]
        med = float(np.median(others)) if len(others) >= 2 else None
        if e > MAX_EXTENT_M:
            reason, ratio = f"{e:.4g} m across (more than {MAX_EXTENT_M:g} m)", e / (ref or (med if med and med < MAX_EXTENT_M else 1.0))
        elif ref is not None and e > JOINT_RATIO * ref:
            reason, ratio = f"{e:.4g} m across while its joints span {ref:.3g} m", e / ref
        elif med and (e > ELEMENT_RATIO * med or e < med / ELEMENT_RATIO):
            reason, ratio = f"{e:.4g} m across while the other elements of {where} measure {med:.3g} m (median)", e / med
        else:
            continue
        seen.add(g.label)
        guess = _unit_guess(ratio) if ratio >= 1 else f"{1 / ratio:.3g}x smaller than the rest: a scale applied twice, or a unit larger than metres"
        out.append(TwinWarning("mesh_unit", f"link {g.link!r} mesh {g.label!r}", f"{reason}: {guess}; checked as given"))
    return out


class _ModelBuilder:
    """Builds one ArticulatedObject (+ its collision bodies) from a SourceModel."""

    def __init__(self, source: SourceFile, model: SourceModel, obj_name: str, prefix: str, category: str,
                 collision_config: CollisionConfig, cache_dir: Path | None):
        self.source, self.model, self.obj_name, self.prefix = source, model, obj_name, prefix
        self.category, self.config, self.cache_dir = category, collision_config, cache_dir
        self.warnings: list[TwinWarning] = []
        T = np.asarray(model.links[model.root].T_world_link, dtype=np.float64).copy()
        if T[2, 2] < 1.0 - 1e-6:  # FunArt's object frames are Z up: keep only the root's origin
            T[:3, :3] = np.eye(3)
        self.T_world_obj = T
        self.T_obj_world = np.linalg.inv(self.T_world_obj)
        points = [g.mesh.vertices for sl in model.links.values() for g in (*sl.collisions, *sl.visuals)]
        self.size_m = float(np.ptp(np.concatenate(points), axis=0).max()) if points else 0.0
        """the largest extent of the object's geometry (m), for ``limit_unit``"""
        self.joint_of = {j.child: j for j in model.joints}
        self.children: dict[str, list[SourceJoint]] = {}
        for j in model.joints:
            self.children.setdefault(j.parent, []).append(j)
        self.jointed_elements = {j.child: label for j in model.joints
                                 if j.type in SWEPT and not self.children.get(j.child) and (label := fie_label(j.child, j.name)) is not None}
        """leaf links on their own joint named like an element: link -> FIE label (module docstring)"""

    # -- frames ---------------------------------------------------------------------------------
    def to_obj(self, g: SourceGeometry) -> SourceGeometry:
        return replace(g, mesh=g.mesh.copy().apply_transform(self.T_obj_world))

    def _is_fie_link(self, link: str) -> str | None:
        """The FIE label of a link that merges into its parent: fixed and named like an element, or a jointed element."""
        if link in self.jointed_elements:
            return self.jointed_elements[link]
        j = self.joint_of.get(link)
        if j is None or j.type != "fixed":
            return None
        return fie_label(link, j.name)

    def body_of(self, link: str) -> str:
        """The link whose body ``link``'s geometry lands on (FIE links merge into their parent)."""
        while self._is_fie_link(link):
            link = self.joint_of[link].parent
        return link

    # -- build ----------------------------------------------------------------------------------
    def build(self, twin: Twin) -> ArticulatedObject:
        model, names = self.model, _Names()
        order = self._order()
        unreachable = sorted(set(model.links) - set(order))
        if unreachable:
            raise TwinFormatError(f"{self.source.path.name}: links {listed(unreachable)} are not connected to the root {model.root!r} by joints")
        bodies = [n for n in order if self.body_of(n) == n]
        body_name = {model.root: BASE}
        for link in bodies:
            if link != model.root:
                text = link[len(self.prefix):] if self.prefix and link.startswith(self.prefix) else link
                body_name[link] = names.unique(text)
        visuals: dict[str, list[SourceGeometry]] = {b: [] for b in bodies}
        collisions: dict[str, list[SourceGeometry]] = {b: [] for b in bodies}
        fies: dict[str, list[tuple[str, str, list[SourceGeometry], SourceJoint | None]]] = {b: [] for b in bodies}
        for link, sl in model.links.items():
            owner = self.body_of(link)
            if sl.visuals and not sl.collisions:  # per source link: a drawer's handle link colliding does not make its front collide
                self.warnings.append(TwinWarning("no_collision", f"link {link!r}", "has visual geometry but no collision geometry: nothing of it can collide"))
            collisions[owner].extend(self.to_obj(g) for g in sl.collisions)
            vis = [self.to_obj(g) for g in (sl.visuals or sl.collisions)]
            label = self._is_fie_link(link)
            if label is not None:
                text = link[len(self.prefix):] if self.prefix and link.startswith(self.prefix) else link
                body_name[link] = names.unique(text)
                fies[owner].append((body_name[link], label, vis, self.joint_of[link] if link in self.jointed_elements else None))
                continue
            for g in vis:  # a visual element named like a handle (PartNet-Mobility's "handle-51") is a FIE too
                element = g.name.rsplit("/", 1)[-1]
                label = fie_label(element) if sl.visuals else None
                if label is not None:
                    fies[owner].append((names.unique(element), label, [g], None))
                else:
                    visuals[owner].append(g)

        parts: list[Part] = []
        base_mesh, base_fies = self._mesh_and_fies(visuals[model.root], fies[model.root], body_name, twin)
        for link in bodies:
            if link == model.root:
                continue
            j = self.joint_of[link]
            mesh, part_fies = self._mesh_and_fies(visuals[link], fies[link], body_name, twin)
            joint = self._joint(j, body_name, self._moving_geometry(link, collisions, visuals), twin)
            where = f"{self.obj_name}/{body_name[link]}"
            twin.links[where], twin.joints[where] = link, j.name
            parts.append(Part(
                body_name[link], part_label((link, j.name), joint.type), joint, mesh=mesh, fies=part_fies,
                extras={"source": {"link": link, "joint": j.name, "joint_type": j.type,
                                   "limits": None if j.limits is None else list(j.limits)}},
            ))
        twin.links[f"{self.obj_name}/{BASE}"] = model.root
        obj = ArticulatedObject(
            self.obj_name, self.category, base_mesh=base_mesh, parts=parts, base_fies=base_fies, T_world_obj=self.T_world_obj,
            source={"format": self.source.format, "path": str(self.source.path), "model": model.name, "root_link": model.root},
        )
        for link in bodies:
            self._collision(twin, obj, body_name[link], collisions[link])
        elements = [g for b in bodies for g in (*collisions[b], *visuals[b])]
        origins = np.array([self.T_obj_world[:3, :3] @ j.origin + self.T_obj_world[:3, 3] for j in model.joints] + [np.zeros(3)])
        travel = max((abs(v) for j in model.joints if j.type == "prismatic" and j.limits for v in j.limits), default=0.0)
        self.warnings.extend(unit_warnings(elements, origins, travel, f"object {self.obj_name!r}"))
        return obj

    def _order(self) -> list[str]:
        out, stack = [], [self.model.root]
        while stack:
            link = stack.pop()
            out.append(link)
            stack.extend(reversed([j.child for j in self.children.get(link, [])]))
        return out

    def _mesh_and_fies(self, visuals: list[SourceGeometry], fies: list[tuple[str, str, list[SourceGeometry], SourceJoint | None]],
                       body_name: dict[str, str], twin: Twin):
        """The body's visual mesh (object frame) with each FIE's faces appended and indexed; a
        jointed element's joint converted like a part's (its warnings, spans and not-checked reasons)."""
        mesh = _concat([g.mesh for g in visuals])
        out: list[FunctionalElement] = []
        for name, label, geoms, source_joint in fies:
            fie_mesh = _concat([g.mesh for g in geoms])
            if fie_mesh is None:
                if source_joint is not None:
                    twin.not_checked[f"{self.obj_name}/{name}"] = "a jointed element without geometry"
                continue
            joint = None
            if source_joint is not None:
                where = f"{self.obj_name}/{name}"
                twin.links[where], twin.joints[where] = source_joint.child, source_joint.name
                moving = np.concatenate([g.mesh.vertices for g in geoms])
                joint = self._joint(source_joint, body_name, moving, twin)
                joint = None if joint.type == "fixed" else joint
            start = 0 if mesh is None else len(mesh.faces)
            mesh = fie_mesh if mesh is None else trimesh.util.concatenate([mesh, fie_mesh])
            out.append(FunctionalElement(name, label, face_indices=np.arange(start, start + len(fie_mesh.faces), dtype=np.int64), joint=joint))
        return mesh, out

    def _moving_geometry(self, link: str, collisions, visuals) -> np.ndarray:
        """(N, 3) object-frame points of the bodies that move with ``link`` (collision, else visual)."""
        pts = []
        stack = [link]
        while stack:
            b = stack.pop()
            for g in collisions.get(b) or visuals.get(b) or []:
                pts.append(g.mesh.vertices)
            stack.extend(j.child for j in self.children.get(b, []))
        return np.concatenate(pts) if pts else np.zeros((0, 3))

    def _joint(self, j: SourceJoint, body_name: dict[str, str], moving: np.ndarray, twin: Twin) -> Joint:
        R, t = self.T_obj_world[:3, :3], self.T_obj_world[:3, 3]
        axis = R @ np.asarray(j.axis, dtype=np.float64)
        axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 0 else np.array([0.0, 0.0, 1.0])
        origin = R @ np.asarray(j.origin, dtype=np.float64) + t
        parent = body_name[self.body_of(j.parent)]
        where = f"{self.obj_name}/{body_name[j.child]}"
        w = f"joint {j.name!r}"
        kind = j.type
        if j.mimic:
            self.warnings.append(TwinWarning("mimic_joint", w, f"mimics {j.mimic!r}; swept on its own"))
        if kind not in (*SWEPT, "fixed"):
            twin.not_checked[where] = f"{kind} joint"
            self.warnings.append(TwinWarning("unsupported_joint", w, f"type {kind!r} (FunArt sweeps revolute, continuous and prismatic joints): kept fixed at rest, not checked"))
            kind = "fixed"
        if kind == "fixed":
            return Joint("fixed", tuple(axis), tuple(origin), parent=parent)
        if kind == "continuous":
            return Joint("continuous", tuple(axis), tuple(origin), parent=parent)
        unit = "rad" if kind == "revolute" else "m"
        if j.limits is None:
            if kind == "revolute":
                what = "a revolute joint without limits" if self.source.format == "urdf" else f"an unlimited hinge ({self.source.format.upper()} has no continuous type)"
                twin.spans[where] = "no limits: swept as a continuous joint over a full turn [-pi, pi]"
                self.warnings.append(TwinWarning("joint_without_limits", w, f"{what}: swept as a continuous joint over a full turn [-pi, pi]"))
                return Joint("continuous", tuple(axis), tuple(origin), parent=parent)
            span = float(np.ptp(moving @ axis)) if len(moving) else 0.0
            if span <= 0:
                twin.not_checked[where] = "prismatic joint without limits and without geometry"
                self.warnings.append(TwinWarning("joint_without_limits", w, "a prismatic joint without limits or geometry: not checked"))
                return Joint("fixed", tuple(axis), tuple(origin), parent=parent)
            twin.spans[where] = f"no limits: swept over [-{span:.4g}, {span:.4g}] m (the moving geometry's extent along the axis)"
            self.warnings.append(TwinWarning("joint_without_limits", w, f"a prismatic joint without limits: {twin.spans[where][len('no limits: '):]}"))
            return Joint("prismatic", tuple(axis), tuple(origin), -span, span, parent)
        lo, hi = j.limits
        self._limit_unit(j, w, kind, lo, hi)
        if hi - lo <= 0:
            hint = " (a URDF <limit> without lower / upper means [0, 0])" if self.source.format == "urdf" else ""
            twin.not_checked[where] = f"range [{lo:.4g}, {hi:.4g}] {unit}"
            self.warnings.append(TwinWarning("joint_zero_range", w, f"range [{lo:.4g}, {hi:.4g}] {unit}: the joint cannot move{hint}; not checked"))
            return Joint("fixed", tuple(axis), tuple(origin), parent=parent)
        if not lo <= 0.0 <= hi:
            new = (min(lo, 0.0), max(hi, 0.0))
            twin.spans[where] = f"range [{lo:.4g}, {hi:.4g}] {unit} does not contain the rest pose: swept over [{new[0]:.4g}, {new[1]:.4g}]"
            self.warnings.append(TwinWarning("rest_outside_limits", w, twin.spans[where]))
            lo, hi = new
        return Joint(kind, tuple(axis), tuple(origin), float(lo), float(hi), parent)

    def _limit_unit(self, j: SourceJoint, where: str, kind: str, lo: float, hi: float) -> None:
        """``limit_unit`` when a revolute range exceeds ``MAX_TURNS`` turns (degrees written as radians) or a
        prismatic travel exceeds ``TRAVEL_RATIO`` times the object's size (millimetres as metres)."""
        if kind == "revolute" and hi - lo > MAX_TURNS * 2 * math.pi * (1 + 1e-3):  # 6.2832 written for 2 pi
            self.warnings.append(TwinWarning("limit_unit", where, f"range [{lo:.4g}, {hi:.4g}] rad is {(hi - lo) / (2 * math.pi):.3g} turns: "
                                             f"probably degrees read as radians ([{math.radians(lo):.4g}, {math.radians(hi):.4g}] rad if so); checked as given"))
        travel = max(abs(lo), abs(hi))
        if kind == "prismatic" and self.size_m > 0 and travel > TRAVEL_RATIO * self.size_m:
            unit = likely_unit(travel / self.size_m)
            guess = f"probably {unit[0]} ([{lo / unit[1]:.4g}, {hi / unit[1]:.4g}] m if so)" if unit else "an unexpected unit or scale"
            self.warnings.append(TwinWarning("limit_unit", where, f"travel [{lo:.4g}, {hi:.4g}] m while the object measures {self.size_m:.3g} m: "
                                             f"{guess}; checked as given"))

    def _collidable(self, g: SourceGeometry) -> trimesh.Trimesh | None:
        """The element as given, or, when it is flat (MuJoCo refuses to build its hull), its hull
        thickened to ``min_thickness_m`` (or nothing, for a needle), with a named warning."""
        ext, outline = flat_outline(g.mesh.vertices)
        if ext >= FLAT_FRACTION * self.config.min_thickness_m:
            return g.mesh
        hull, _ = clean_hull(outline, self.config.min_thickness_m)
        what = "left out" if hull is None else f"checked as its hull thickened to {1000 * self.config.min_thickness_m:g} mm"
        why = ("MuJoCo cannot build the convex hull of a coplanar mesh" if ext <= 1e-9 else
               f"thinner than the {1000 * self.config.min_thickness_m:g} mm a sweep's contacts resolve")
        self.warnings.append(TwinWarning("flat_collision", f"link {g.link!r} collision mesh {g.label!r}",
                                         f"flat ({1000 * ext:.3g} mm thick): {why}; {what}"))
        return hull

    def _collision(self, twin: Twin, obj: ArticulatedObject, body: str, geoms: list[SourceGeometry]) -> None:
        hulls: list[trimesh.Trimesh] = []
        notes: list[str] = []
        for g in geoms:
            if g.approximation in DECOMPOSED_APPROXIMATIONS:
                result = decompose_mesh(g.mesh, self.config, self.cache_dir)
                notes.append(f"{g.label}: approximation {g.approximation!r} decomposed by FunArt ({result.method}, {len(result.hulls)} pieces)")
                self.warnings.append(TwinWarning("collision_approximation", f"link {g.link!r} collider {g.name!r}", notes[-1].split(": ", 1)[1]))
                pieces = result.hulls
            else:
                pieces = [self._collidable(g)]
            for piece in pieces:
                if piece is None:
                    continue
                twin.geometry[hull_name(obj.name, body, len(hulls))] = replace(g, mesh=piece)
                hulls.append(piece)
        twin.collision.results[(obj.name, body)] = CollisionResult(hulls, "source", notes)


def _subtree(model: SourceModel, root: str, name: str) -> SourceModel:
    keep, stack = set(), [root]
    while stack:
        link = stack.pop()
        keep.add(link)
        stack.extend(j.child for j in model.joints if j.parent == link)
    return SourceModel(name, root, {k: v for k, v in model.links.items() if k in keep}, [j for j in model.joints if j.child in keep and j.parent in keep])


def split_models(model: SourceModel) -> list[SourceModel]:
    """The objects of one source tree. A root that holds bodies only by fixed joints is a scene
    (a URDF "world" link, MuJoCo's world body, a USD stage): each such body becomes an object,
    and the root's own geometry (a floor, walls), if any, one more static object. A root without
    geometry that holds a single body is dropped (that body is the object)."""
    root = model.links[model.root]
    out = [j for j in model.joints if j.parent == model.root]
    has_geometry = bool(root.visuals or root.collisions)
    if not out or any(j.type != "fixed" for j in out) or (len(out) == 1 and has_geometry):
        return [model]
    if len(out) == 1:
        return split_models(_subtree(model, out[0].child, model.name))
    models = [m for j in out for m in split_models(_subtree(model, j.child, j.child))]
    if has_geometry:
        models.append(SourceModel(model.root, model.root, {model.root: root}, []))
    return models


def build_twin(source: SourceFile, category: str = "object", collision_config: CollisionConfig | None = None,
               cache_dir: Path | None = None) -> Twin:
    """The ``Twin`` of a read file (see the module docstring); ``collision_config`` / ``cache_dir``
    only for USD colliders that ask for a convex decomposition."""
    objects_names = _Names({"room", "obstacle"})  # geom-name prefixes of the MuJoCo naming contract (funart.sim_check.model)
    twin = Twin(source.path, source.format, SceneGraph(sanitize_name(source.path.stem)), SceneCollision(), warnings=list(source.warnings))
    objects = []
    for model in [m for top in source.models for m in split_models(top)]:
        text, prefix = _object_and_prefix(model)
        builder = _ModelBuilder(source, model, objects_names.unique(text), prefix, category, collision_config or CollisionConfig(), cache_dir)
        objects.append(builder.build(twin))
        twin.warnings.extend(builder.warnings)
    name = objects[0].name if len(objects) == 1 else twin.scene.name  # one object: the scene is named after it
    twin.scene = SceneGraph(name, objects, source={"format": source.format, "path": str(source.path)})
    return twin
