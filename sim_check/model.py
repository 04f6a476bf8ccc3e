"""A compiled MuJoCo model of a scene, prepared for kinematic sweeps (no dynamics).

Wraps ``mujoco.MjModel`` / ``MjData`` thinly (like mink's ``Configuration``) and indexes the
names the exporter writes (``funart.export.mjcf`` contract):

- bodies ``{obj}__base`` (welded to the world: no joint) and ``{obj}__{part}``;
- joints ``{obj}__{part}`` (qpos = the part's joint value q, rad or m);
- collision geoms ``{obj}__{body}__hull{i}``, room geoms ``room__floor``, ``room__wall_south``...;
- obstacle geoms added here for plan checks: ``obstacle__{name}__{i}``.

Preparation (MuJoCo facts: ../shared/reference/export-and-simulation.md):

- parent filtering is disabled (``mjDSBL_FILTERPARENT``) so a knob on a door reports contacts
  with the door; the base is welded, so door-vs-carcass contacts are reported anyway;
- every collision geom gets ``gap = probe_m / 2`` and ``margin = 0``: MuJoCo then reports pairs
  up to ``probe_m`` apart with their true signed distance (clearance), without inflating them;
- contact exclusions are removed, so no pair is silently skipped;
- geoms that are not collision geoms (visual meshes) get contype = conaffinity = 0;
- MuJoCo keeps one ``mj_collision``'s contacts in the model's arena and, when it is full, drops
  the rest with only a warning ("Too many contacts", ``mjWARN_CONTACTFULL``), which would hide
  collisions in a large scene: ``detect_contacts`` recompiles with 4x the arena and reruns. The
  warning's counter is what it watches; MuJoCo prints a warning only on its first occurrence, so
  the counter starts at 1 (no text on stderr or in MUJOCO_LOG.TXT for a case handled here).

Pairs of static bodies (base vs wall, base vs another object's base) are never checked by
``mj_collision``; ``geom_distance`` (``mj_geomDistance``) answers those.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from funart.errors import SimCheckError, listed
from funart.geometry import is_rigid, quat_from_matrix

log = logging.getLogger(__name__)

BASE_SUFFIX = "__base"
ROOM_PREFIX = "room__"
OBSTACLE_PREFIX = "obstacle__"
_HULL_RE = re.compile(r"^(?P<body>.+)__hull(?P<i>\d+)$")
MAX_ARENA_BYTES = 16 << 30  # detect_contacts gives up beyond this (a scene that needs it has a modelling problem)

PartnerClass = Literal["parent", "sibling", "object", "room", "obstacle"]
# Geom categories (integer codes in SimModel.geom_kind)
KIND_NONE, KIND_OBJECT, KIND_ROOM, KIND_OBSTACLE = 0, 1, 2, 3
PARTNER_CLASSES: tuple[str, ...] = ("parent", "sibling", "object", "room", "obstacle")


@dataclass(frozen=True, eq=False)
class Obstacle:
    """Extra static geometry (e.g. a robot arm's links) for plan checks, world frame, m.

    kind "box": ``size`` = (3,) half extents; "sphere": (1,) radius; "capsule": (radius,
    half length) along the local z axis; "mesh": ``mesh`` a trimesh.Trimesh (its convex hull is
    what MuJoCo collides; pass convex pieces as separate obstacles). ``T_world_geom``: (4, 4)
    pose of the primitive / the mesh's frame.
    """

    name: str
    kind: Literal["box", "sphere", "capsule", "mesh"]
    size: tuple[float, ...] = ()
    T_world_geom: np.ndarray = field(default_factory=lambda: np.eye(4))
    mesh: object | None = None

    def __post_init__(self) -> None:
        if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", self.name or ""):
            raise SimCheckError(f"obstacle name {self.name!r}: expected [A-Za-z_][A-Za-z0-9_]*")
        need = {"box": 3, "sphere": 1, "capsule": 2, "mesh": 0}
        if self.kind not in need:
            raise SimCheckError(f"obstacle[{self.name}].kind: {self.kind!r}, expected one of {listed(need)}")
        size = tuple(float(s) for s in self.size)
        if len(size) != need[self.kind] or not all(np.isfinite(s) and s > 0 for s in size):
            raise SimCheckError(f"obstacle[{self.name}].size: expected {need[self.kind]} positive finite numbers for a {self.kind}, got {self.size!r}")
        object.__setattr__(self, "size", size)
        T = np.asarray(self.T_world_geom, dtype=np.float64)
        if not is_rigid(T):
            raise SimCheckError(f"obstacle[{self.name}].T_world_geom: expected a (4, 4) rigid transform")
        object.__setattr__(self, "T_world_geom", T)
        if self.kind == "mesh":
            import trimesh

            if not isinstance(self.mesh, trimesh.Trimesh) or len(self.mesh.vertices) < 4:
                raise SimCheckError(f"obstacle[{self.name}].mesh: expected a trimesh.Trimesh with >= 4 vertices")
            if np.linalg.matrix_rank(self.mesh.vertices - self.mesh.vertices.mean(0), tol=1e-6) < 3:
                raise SimCheckError(f"obstacle[{self.name}].mesh: the mesh is flat (MuJoCo's hull needs volume)")


def add_obstacles(spec, obstacles: Iterable[Obstacle]) -> None:
    """Add ``obstacles`` to ``spec`` as static world geoms named ``obstacle__{name}__0``."""
    import mujoco

    names = [o.name for o in obstacles]
    if len(set(names)) != len(names):
        raise SimCheckError(f"obstacles: duplicate names {listed(sorted({n for n in names if names.count(n) > 1}))}")
    for ob in obstacles:
        g = spec.worldbody.add_geom()
        g.name = f"{OBSTACLE_PREFIX}{ob.name}__0"
        g.pos = ob.T_world_geom[:3, 3].tolist()
        g.quat = quat_from_matrix(ob.T_world_geom[:3, :3]).tolist()
        g.rgba = [0.9, 0.3, 0.1, 0.5]
        if ob.kind == "box":
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            g.size = list(ob.size)
        elif ob.kind == "sphere":
            g.type = mujoco.mjtGeom.mjGEOM_SPHERE
            g.size = [ob.size[0], 0.0, 0.0]
        elif ob.kind == "capsule":
            g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            g.size = [ob.size[0], ob.size[1], 0.0]
        else:
            mesh = spec.add_mesh()
            mesh.name = f"{OBSTACLE_PREFIX}{ob.name}__mesh"
            mesh.uservert = np.asarray(ob.mesh.vertices, dtype=np.float64).ravel().tolist()
            mesh.userface = np.asarray(ob.mesh.faces, dtype=np.int64).ravel().tolist()
            g.type = mujoco.mjtGeom.mjGEOM_MESH
            g.meshname = mesh.name


def _body_of_geom_name(name: str) -> str | None:
    m = _HULL_RE.match(name)
    return m.group("body") if m else None


class SimModel:
    """A compiled, sweep-ready MuJoCo model with name indices.

    Attributes (G geoms, B bodies): ``model``, ``data``; ``objects``: object names;
    ``body_object``: (B,) int index into ``objects`` (-1 for the world / unknown);
    ``geom_kind``: (G,) int (KIND_*); ``geom_object``: (G,) int (-1 outside objects);
    ``collision_geoms``: (K,) int ids of the geoms that take part in collision;
    ``rest_overlap_m``: (B, B) how deep the authored geometry of two bodies overlapped at rest
    before the exporter trimmed it (``set_rest_overlaps``; 0 when unknown).
    """

    def __init__(self, spec, probe_m: float = 0.01, obstacles: Sequence[Obstacle] = ()):
        import mujoco

        if not (np.isfinite(probe_m) and probe_m >= 0):
            raise SimCheckError(f"probe_m: expected a finite distance >= 0 m, got {probe_m!r}")
        spec = spec.copy()
        for ex in list(spec.excludes):
            spec.delete(ex)
        if obstacles:
            add_obstacles(spec, obstacles)
        try:
            self.model = spec.compile()
        except ValueError as exc:
            raise SimCheckError(f"the MuJoCo model does not compile: {exc}") from exc
        self.spec = spec
        self.probe_m = float(probe_m)
        m = self.model
        self.data = mujoco.MjData(m)
        self._contact_full = _quiet_contact_full(self.data)  # live view of data.warning[...]
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)

        self.body_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) or "" for i in range(m.nbody)]
        self.geom_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) or f"geom{i}" for i in range(m.ngeom)]
        self.joint_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) or "" for i in range(m.njnt)]
        self._body_id = {n: i for i, n in enumerate(self.body_names) if n}
        self._joint_id = {n: i for i, n in enumerate(self.joint_names) if n}

        self.objects = sorted(n[: -len(BASE_SUFFIX)] for n in self.body_names if n.endswith(BASE_SUFFIX))
        self.body_object = np.full(m.nbody, -1, dtype=np.int64)
        for i, name in enumerate(self.body_names):
            self.body_object[i] = self._object_index(name)

        kind = np.zeros(m.ngeom, dtype=np.int64)
        for g, name in enumerate(self.geom_names):
            body = int(m.geom_bodyid[g])
            if name.startswith(OBSTACLE_PREFIX):
                kind[g] = KIND_OBSTACLE
            elif name.startswith(ROOM_PREFIX):
                kind[g] = KIND_ROOM
            elif _body_of_geom_name(name) is not None and self.body_object[body] >= 0:
                kind[g] = KIND_OBJECT
        self.geom_kind = kind
        self.geom_object = np.where(kind == KIND_OBJECT, self.body_object[m.geom_bodyid], -1)
        coll = kind != KIND_NONE
        self.collision_geoms = np.flatnonzero(coll)
        if len(self.collision_geoms) == 0:
            raise SimCheckError(
                "the MuJoCo model has no collision geoms named '{obj}__{body}__hull{i}', 'room__*' or 'obstacle__*'"
            )
        self._collision_mask = coll
        self.set_active(None)
        m.geom_margin[:] = 0.0
        m.geom_gap[:] = np.where(coll, self.probe_m / 2.0, 0.0)
        self.rest_overlap_m = np.zeros((m.nbody, m.nbody))
        self._children = [[] for _ in range(m.nbody)]
        for b in range(1, m.nbody):
            self._children[int(m.body_parentid[b])].append(b)
        self.reset()

    @classmethod
    def from_mjcf(cls, path, probe_m: float = 0.01, obstacles: Sequence[Obstacle] = ()) -> "SimModel":
        """A SimModel of an exported MJCF file (``funart.export.mjcf.export_mjcf``'s scene.xml)."""
        from pathlib import Path

        from funart.twins.mjcf import load_mjspec

        return cls(load_mjspec(Path(path), SimCheckError, " (expected the exporter's scene.xml)"), probe_m, obstacles)

    def set_rest_overlaps(self, collision) -> None:
        """Take each body pair's authored rest overlap (m) from a ``SceneCollision``'s results
        (``CollisionResult.rest_overlap_m``, written by the exporter's rest trimming)."""
        for (obj, body), result in collision.items():
            a = self._body_id.get(f"{obj}__{body}")
            for partner, depth in getattr(result, "rest_overlap_m", {}).items():
                b = self._body_id.get(f"{obj}__{partner}")
                if a is not None and b is not None:
                    d = max(float(depth), self.rest_overlap_m[a, b])
                    self.rest_overlap_m[a, b] = self.rest_overlap_m[b, a] = d

    # -- names ---------------------------------------------------------------------------------
    def _object_index(self, body_name: str) -> int:
        best, best_len = -1, -1
        for i, obj in enumerate(self.objects):
            prefix = obj + "__"
            if body_name.startswith(prefix) and len(prefix) > best_len:
                best, best_len = i, len(prefix)
        return best

    def body_id(self, name: str) -> int:
        if name not in self._body_id:
            raise SimCheckError(f"the MuJoCo model has no body {name!r}. Available bodies: {listed(sorted(self._body_id))}")
        return self._body_id[name]

    def joint_id(self, obj: str, part: str) -> int:
        name = f"{obj}__{part}"
        if name not in self._joint_id:
            raise SimCheckError(f"the MuJoCo model has no joint {name!r}. Available joints: {listed(sorted(self._joint_id))}")
        return self._joint_id[name]

    def part_body(self, obj: str, part: str) -> int:
        return self.body_id(f"{obj}__{part}")

    def subtree(self, body: int) -> np.ndarray:
        """(N,) int ids of ``body`` and all its descendants."""
        out, stack = [], [body]
        while stack:
            b = stack.pop()
            out.append(b)
            stack.extend(self._children[b])
        return np.array(sorted(out), dtype=np.int64)

    def body_geoms(self, bodies: Iterable[int]) -> np.ndarray:
        """(K,) int collision geom ids on the given bodies."""
        mask = np.isin(self.model.geom_bodyid, np.fromiter(bodies, dtype=np.int64))
        mask &= self.geom_kind != KIND_NONE
        return np.flatnonzero(mask)

    def partner_label(self, geom: int) -> str:
        """Human name of a partner: its body (``cab__base``) or its room/obstacle geom."""
        if self.geom_kind[geom] in (KIND_ROOM, KIND_OBSTACLE):
            return self.geom_names[geom]
        return self.body_names[int(self.model.geom_bodyid[geom])]

    def partner_labels(self) -> list[str]:
        """``partner_label`` of every geom (computed once)."""
        if getattr(self, "_partner_labels", None) is None:
            self._partner_labels = [self.partner_label(g) for g in range(self.model.ngeom)]
        return self._partner_labels

    def set_active(self, geoms: np.ndarray | None, token: object = None) -> None:
        """Restrict collision detection to pairs involving ``geoms`` (None: all collision geoms).

        MuJoCo pairs two geoms when (contype1 & conaffinity2) or (contype2 & conaffinity1):
        active geoms get contype 1, every collision geom conaffinity 1, so pairs of two inactive
        geoms (parts not being swept, whose contacts cannot change) are skipped in mj_collision.
        """
        key = token if token is not None else (None if geoms is None else np.asarray(geoms, dtype=np.int64).tobytes())
        if getattr(self, "_active_key", 0) is key or getattr(self, "_active_key", 0) == key:  # already set
            return
        self._active_key = key
        m, coll = self.model, self._collision_mask
        if geoms is None:
            m.geom_contype[:] = np.where(coll, 1, 0)
        else:
            active = np.zeros(m.ngeom, dtype=bool)
            active[np.asarray(geoms, dtype=np.int64)] = True
            m.geom_contype[:] = np.where(coll & active, 1, 0)
        m.geom_conaffinity[:] = np.where(coll, 1, 0)

    # -- state ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """All joints at rest (qpos = 0), kinematics updated."""
        self.data.qpos[:] = 0.0
        self.forward_kinematics()

    def set_q(self, joint: int, value: float) -> None:
        self.data.qpos[self.model.jnt_qposadr[joint]] = value

    def forward_kinematics(self) -> None:
        import mujoco

        # Only positions are needed: mj_kinematics (not mj_forward, ~3x slower) then mj_collision.
        mujoco.mj_kinematics(self.model, self.data)

    def detect_contacts(self) -> None:
        """``mj_collision`` at the current state with no contact dropped (into ``self.data.contact``).

        When the arena overflows (MuJoCo's contact-full warning, or its out-of-memory error in
        the narrow phase) the model is recompiled with 4x the arena, keeping this model's
        collision settings and state, and detection reruns.
        """
        import mujoco

        while True:
            full = self._contact_full
            before = full.number
            try:
                mujoco.mj_collision(self.model, self.data)
                overflow = full.number > before
            except mujoco.FatalError as exc:
                if "out of memory" not in str(exc):
                    raise
                overflow = True
            if not overflow:
                return
            self._grow_arena()

    def _grow_arena(self) -> None:
        import mujoco

        old_m, ncon = self.model, self.data.ncon
        size = 4 * int(old_m.narena)
        if size > MAX_ARENA_BYTES:
            self._fresh_data(old_m)  # an interrupted mj_collision may leave its stack behind: callers may go on
            raise SimCheckError(
                f"collision detection needs more than {MAX_ARENA_BYTES >> 30} GiB of MuJoCo arena at this state "
                f"({ncon} contacts fit in {old_m.narena >> 20} MiB; {len(self.collision_geoms)} collision geoms): "
                "too many collision parts close together; decompose with fewer convex parts"
            )
        self.spec.memory = size
        try:
            m = self.spec.compile()
            self._fresh_data(m)
        except (ValueError, mujoco.FatalError) as exc:
            self._fresh_data(old_m)
            raise SimCheckError(f"cannot allocate a MuJoCo arena of {size >> 20} MiB for this scene's contacts: {exc}") from None
        m.opt.disableflags = old_m.opt.disableflags
        for name in ("geom_contype", "geom_conaffinity", "geom_margin", "geom_gap"):
            getattr(m, name)[:] = getattr(old_m, name)
        self.model = m
        (log.warning if size > 1 << 30 else log.info)("MuJoCo arena full at %d contacts: recompiled with %d MiB", ncon, size >> 20)

    def _fresh_data(self, m) -> None:
        """New MjData of ``m`` at the current joint values (kinematics updated)."""
        import mujoco

        d = mujoco.MjData(m)
        d.qpos[:] = self.data.qpos
        self._contact_full = _quiet_contact_full(d)
        mujoco.mj_kinematics(m, d)
        self.data = d

    def collide(self) -> tuple[np.ndarray, np.ndarray]:
        """Run collision detection at the current state: ((n, 2) int geom ids, (n,) float dist m)."""
        self.detect_contacts()
        n = self.data.ncon
        if n == 0:
            return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
        return np.array(self.data.contact.geom[:n], dtype=np.int64), np.array(self.data.contact.dist[:n])

    def geom_distance(self, g1: int, g2: int, distmax: float) -> float:
        """Signed distance (m) of two geoms at the current state, capped at ``distmax``."""
        import mujoco

        return float(mujoco.mj_geomDistance(self.model, self.data, int(g1), int(g2), float(distmax), None))

    def min_distance(self, geoms_a: Sequence[int], geoms_b: Sequence[int], distmax: float) -> tuple[float, int, int]:
        """Smallest signed distance between two geom sets: (dist m, geom a, geom b); inf if empty."""
        best = (np.inf, -1, -1)
        for ga in geoms_a:
            for gb in geoms_b:
                dist = self.geom_distance(ga, gb, distmax)
                if dist < best[0]:
                    best = (dist, int(ga), int(gb))
        return best

    # -- geometry ------------------------------------------------------------------------------
    def geom_points(self, geom: int) -> np.ndarray:
        """(P, 3) float64 world points spanning the geom at the current state (mesh vertices, or
        the corners of a primitive's local bounding box)."""
        import mujoco

        m, d = self.model, self.data
        if m.geom_type[geom] == mujoco.mjtGeom.mjGEOM_MESH:
            mid = int(m.geom_dataid[geom])
            adr, num = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
            local = np.asarray(m.mesh_vert[adr : adr + num], dtype=np.float64)
        else:
            s = m.geom_size[geom]
            t = int(m.geom_type[geom])
            if t == mujoco.mjtGeom.mjGEOM_BOX:
                half = s[:3]
            elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
                half = np.array([s[0]] * 3)
            elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
                half = np.array([s[0], s[0], s[0] + s[1]])
            elif t == mujoco.mjtGeom.mjGEOM_CYLINDER:
                half = np.array([s[0], s[0], s[1]])
            else:
                half = np.full(3, float(m.geom_rbound[geom]))
            signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
            local = signs * half
        R = np.asarray(d.geom_xmat[geom], dtype=np.float64).reshape(3, 3)
        return local @ R.T + d.geom_xpos[geom]

    def points_of(self, geoms: Iterable[int]) -> np.ndarray:
        pts = [self.geom_points(g) for g in geoms]
        return np.concatenate(pts) if pts else np.zeros((0, 3))

    def rest_boxes(self) -> dict[int, np.ndarray]:
        """Geom id -> (2, 3) world axis-aligned box of every collision geom at rest (cached)."""
        if getattr(self, "_rest_boxes", None) is None:
            self.reset()
            self._rest_boxes = {}
            for g in map(int, self.collision_geoms):
                p = self.geom_points(g)
                self._rest_boxes[g] = np.stack([p.min(0), p.max(0)])
        return self._rest_boxes

    def thinnest_extent(self, geoms: Iterable[int]) -> float:
        """Smallest principal-axis extent (m) over the given geoms (inf when there are none)."""
        best = np.inf
        for g in geoms:
            p = self.geom_points(g)
            if len(p) < 4:
                continue
            c = p - p.mean(0)
            _, _, vt = np.linalg.svd(c, full_matrices=False)
            ext = np.ptp(c @ vt.T, axis=0)
            best = min(best, float(ext.min()))
        return best

    def joint_frame(self, joint: int) -> tuple[str, np.ndarray, np.ndarray]:
        """(type, unit axis (3,), anchor (3,)) of a joint in the world at the current state."""
        import mujoco

        t = int(self.model.jnt_type[joint])
        kind = {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide"}.get(t)
        if kind is None:
            raise SimCheckError(f"joint {self.joint_names[joint]!r}: only hinge and slide joints can be swept, got type {t}")
        return kind, np.array(self.data.xaxis[joint]), np.array(self.data.xanchor[joint])


def _quiet_contact_full(data):
    """Mark the contact-full warning as already reported on ``data`` (MuJoCo prints a warning
    only the first time; ``SimModel.detect_contacts`` handles this one) and return its live
    counter."""
    import mujoco

    full = data.warning[mujoco.mjtWarning.mjWARN_CONTACTFULL]
    full.number = max(1, full.number)
    return full
