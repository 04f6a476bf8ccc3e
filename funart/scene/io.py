"""Versioned JSON on disk for scene graphs (the one interchange format between stages).

Layout of a scene folder::

    scene_graph.json     schema "funart.scene_graph", version SCHEMA_VERSION
    meshes/<obj>__<part>.ply, meshes/<obj>__base.ply     binary PLY, object frame, m
    arrays.npz           index arrays (FIE face regions, node masks), keys "<node id>__<field>"

Paths inside the JSON are relative to the folder. ``save_scene`` replaces the folder atomically;
``write_scene`` writes into an existing folder (for callers that manage atomicity themselves).
Every field is validated on load; errors name the file, the JSON path and the expected value.

Versions: 2 adds ``joint`` to FIEs (knobs, buttons and switches are FIEs with their own joint,
never parts). Version-1 files are still read: ``funart.scene.migrate.upgrade_v1_object`` turns
their knob / button / switch parts into jointed FIEs of the parent body and their wheel parts
into void parts, and records what it did in ``object.extras["migrated_from_v1"]``.
"""

from __future__ import annotations


import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from funart.errors import SceneFormatError, listed, shown
from funart.fsio import atomic_output_dir, atomic_write_bytes, npz_bytes, read_npz
from funart.scene.graph import Room, SceneGraph
from funart.scene.joint import Joint
from funart.scene.objects import ArticulatedObject, FunctionalElement, Grounding, Part, Scores

SCHEMA_NAME = "funart.scene_graph"
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)
SCENE_FILE = "scene_graph.json"
ARRAYS_FILE = "arrays.npz"


# ------------------------------------------------------------------------------------------------
# writing
# ------------------------------------------------------------------------------------------------
class _Writer:
    def __init__(self, folder: Path):
        self.folder = folder
        self.arrays: dict[str, np.ndarray] = {}
        self.files: dict[str, bytes] = {}

    def mesh(self, mesh: trimesh.Trimesh | None, stem: str) -> str | None:
        if mesh is None:
            return None
        rel = f"meshes/{stem}.ply"
        self.files[rel] = trimesh.exchange.ply.export_ply(mesh, encoding="binary", include_attributes=False)
        return rel

    def array(self, arr: np.ndarray | None, key: str) -> dict | None:
        if arr is None:
            return None
        self.arrays[key] = np.asarray(arr)
        return {"file": ARRAYS_FILE, "key": key}


def _mat(T: np.ndarray | None) -> list | None:
    return None if T is None else np.asarray(T, dtype=np.float64).round(12).tolist()


def _scores(s: Scores | None) -> dict | None:
    if s is None:
        return None
    return {"predictor": s.predictor, "simulation": s.simulation, "fused": s.fused, "class_probs": dict(s.class_probs)}


def _grounding(g: Grounding | None, w: _Writer, node_key: str) -> dict | None:
    if g is None:
        return None
    return {
        "bbox_min": list(g.bbox_min),
        "bbox_max": list(g.bbox_max),
        "mask": w.array(g.mask, f"{node_key}__mask"),
        "mask_domain": g.mask_domain,
    }


def _fie(f: FunctionalElement, w: _Writer, node_key: str) -> dict:
    return {
        "name": f.name,
        "label": f.label,
        "face_indices": w.array(f.face_indices, f"{node_key}__faces"),
        "T_obj_fie": _mat(f.T_obj_fie),
        "grounding": _grounding(f.grounding, w, node_key),
        "scores": _scores(f.scores),
        "extras": f.extras,
        "joint": None if f.joint is None else _joint(f.joint),
    }


def _joint(j: Joint) -> dict:
    return {
        "type": j.type,
        "axis": list(j.axis),
        "origin": list(j.origin),
        "lower": j.lower,
        "upper": j.upper,
        "parent": j.parent,
    }


def scene_to_dict(scene: SceneGraph, w: _Writer) -> dict:
    objects = []
    for obj in scene.objects:
        parts = []
        for p in obj.parts:
            key = f"{obj.name}__{p.name}"
            parts.append(
                {
                    "name": p.name,
                    "label": p.label,
                    "kind": p.kind,
                    "joint": _joint(p.joint),
                    "mesh": w.mesh(p.mesh, key),
                    "free_range": None if p.free_range is None else list(p.free_range),
                    "grounding": _grounding(p.grounding, w, key),
                    "scores": _scores(p.scores),
                    "fies": [_fie(f, w, f"{key}__{f.name}") for f in p.fies],
                    "extras": p.extras,
                }
            )
        objects.append(
            {
                "name": obj.name,
                "category": obj.category,
                "T_world_obj": _mat(obj.T_world_obj),
                "base_mesh": w.mesh(obj.base_mesh, f"{obj.name}__base"),
                "base_fies": [_fie(f, w, f"{obj.name}__{f.name}") for f in obj.base_fies],
                "parts": parts,
                "source": obj.source,
                "grounding": _grounding(obj.grounding, w, obj.name),
                "scores": _scores(obj.scores),
                "extras": obj.extras,
            }
        )
    room = None
    if scene.room is not None:
        r = scene.room
        room = {
            "size_x_m": r.size_x_m,
            "size_y_m": r.size_y_m,
            "height_m": r.height_m,
            "wall_thickness_m": r.wall_thickness_m,
            "has_ceiling": r.has_ceiling,
            "origin_m": list(r.origin_m),
        }
    return {
        "schema": SCHEMA_NAME,
        "version": SCHEMA_VERSION,
        "name": scene.name,
        "room": room,
        "objects": objects,
        "edges": [{"child": e.child, "parent": e.parent, "kind": e.kind} for e in scene.edges()],
        "source": scene.source,
        "extras": scene.extras,
    }


def _json_default(value: Any):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _check_json_finite(value: Any, where: str) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise SceneFormatError(f"{where}: non-finite number {shown(value)} cannot be written")
    if isinstance(value, dict):
        for k, v in value.items():
            _check_json_finite(v, f"{where}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_json_finite(v, f"{where}[{i}]")


def write_scene(scene: SceneGraph, folder: str | Path) -> Path:
    """Write ``scene`` into ``folder`` (created if needed); returns the JSON path."""
    folder = Path(folder)
    w = _Writer(folder)
    data = scene_to_dict(scene, w)
    _check_json_finite(data, "scene")
    text = json.dumps(data, indent=1, default=_json_default, allow_nan=False)
    for rel, payload in w.files.items():
        atomic_write_bytes(folder / rel, payload)
    if w.arrays:
        atomic_write_bytes(folder / ARRAYS_FILE, npz_bytes(w.arrays))
    atomic_write_bytes(folder / SCENE_FILE, text.encode())
    return folder / SCENE_FILE


def save_scene(scene: SceneGraph, folder: str | Path) -> Path:
    """Write ``scene`` to ``folder``, replacing it atomically; returns the JSON path."""
    folder = Path(folder)
    with atomic_output_dir(folder) as tmp:
        write_scene(scene, tmp)
    return folder / SCENE_FILE


# ------------------------------------------------------------------------------------------------
# reading
# ------------------------------------------------------------------------------------------------
class _Reader:
    def __init__(self, json_path: Path):
        self.path = json_path
        self.folder = json_path.parent
        self._arrays: dict[str, np.ndarray] | None = None

    def fail(self, where: str, msg: str) -> SceneFormatError:
        return SceneFormatError(f"{self.path}: {where}: {msg}")

    def get(self, d: dict, key: str, where: str, types: type | tuple, optional: bool = False):
        if not isinstance(d, dict):
            raise self.fail(where, f"expected an object, got {type(d).__name__}")
        if key not in d:
            if optional:
                return None
            raise self.fail(f"{where}.{key}", "missing required field")
        value = d[key]
        if value is None and optional:
            return None
        if isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
            raise self.fail(f"{where}.{key}", f"expected {types}, got {shown(value)}")
        if not isinstance(value, types):
            raise self.fail(f"{where}.{key}", f"expected {getattr(types, '__name__', types)}, got {type(value).__name__} ({shown(value, 80)})")
        return value

    def inside(self, rel: str, where: str) -> Path:
        """``folder / rel`` when it stays inside the scene folder (no ``..``, absolute paths or
        symlinks out of it): a scene file names only its own files."""
        path = self.folder / rel
        root = self.folder.resolve()
        if Path(rel).is_absolute() or root not in path.resolve().parents:
            raise self.fail(where, f"{rel} is outside the scene folder {self.folder}; a scene names only files inside its folder")
        return path

    def mesh(self, rel: str | None, where: str) -> trimesh.Trimesh | None:
        if rel is None:
            return None
        path = self.inside(rel, where)
        if not path.is_file():
            raise self.fail(where, f"mesh file {path} does not exist")
        try:
            mesh = trimesh.load(path, force="mesh", process=False)
        except Exception as exc:  # trimesh raises many types on corrupt files
            raise self.fail(where, f"cannot read mesh {path}: {exc}") from exc
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise self.fail(where, f"mesh {path} is empty")
        return mesh

    def array(self, ref: dict | None, where: str) -> np.ndarray | None:
        if ref is None:
            return None
        if not isinstance(ref, dict) or "key" not in ref or "file" not in ref:
            raise self.fail(where, f"expected {{'file': ..., 'key': ...}}, got {ref!r}")
        path = self.inside(str(ref["file"]), where)
        if self._arrays is None or ref["file"] != ARRAYS_FILE:
            if not path.is_file():
                raise self.fail(where, f"array file {path} does not exist")
            try:
                arrays = read_npz(path)
            except Exception as exc:
                raise self.fail(where, f"cannot read {path}: {exc}") from exc
            if ref["file"] == ARRAYS_FILE:
                self._arrays = arrays
        else:
            arrays = self._arrays
        if ref["key"] not in arrays:
            raise self.fail(where, f"array {ref['key']!r} not found in {path}")
        return arrays[ref["key"]]

    def build(self, where: str, factory, *args, **kwargs):
        """Construct a dataclass, re-raising its validation error with file and JSON path."""
        try:
            return factory(*args, **kwargs)
        except SceneFormatError as exc:
            raise self.fail(where, str(exc)) from None


def _read_scores(r: _Reader, d: dict | None, where: str) -> Scores | None:
    if d is None:
        return None
    probs = r.get(d, "class_probs", where, dict, optional=True) or {}
    return r.build(
        where,
        Scores,
        predictor=r.get(d, "predictor", where, (int, float), optional=True),
        simulation=r.get(d, "simulation", where, (int, float), optional=True),
        fused=r.get(d, "fused", where, (int, float), optional=True),
        class_probs=probs,
    )


def _read_grounding(r: _Reader, d: dict | None, where: str) -> Grounding | None:
    if d is None:
        return None
    return r.build(
        where,
        Grounding,
        bbox_min=r.get(d, "bbox_min", where, list),
        bbox_max=r.get(d, "bbox_max", where, list),
        mask=r.array(r.get(d, "mask", where, dict, optional=True), f"{where}.mask"),
        mask_domain=r.get(d, "mask_domain", where, str, optional=True),
    )


def _read_node_fields(r: _Reader, d: dict, where: str) -> dict[str, Any]:
    """The fields every object, part and FIE node carries: grounding, scores, extras."""
    return {
        "grounding": _read_grounding(r, r.get(d, "grounding", where, dict, optional=True), f"{where}.grounding"),
        "scores": _read_scores(r, r.get(d, "scores", where, dict, optional=True), f"{where}.scores"),
        "extras": r.get(d, "extras", where, dict, optional=True) or {},
    }


def _read_list(r: _Reader, d: dict, key: str, where: str, read) -> list:
    """``read(r, item, where)`` of each item of the optional list ``d[key]``."""
    return [read(r, item, f"{where}.{key}[{i}]") for i, item in enumerate(r.get(d, key, where, list, optional=True) or [])]


MAX_REVOLUTE_RANGE_RAD = 2 * math.pi + 1e-6
"""a revolute range wider than one turn is refused in scene files (a freely turning joint is
``continuous``; 20 rad was a unit error that the sweeps then took at face value)"""


def _read_joint(r: _Reader, jd: dict, jw: str) -> Joint:
    joint = r.build(
        jw,
        Joint,
        type=r.get(jd, "type", jw, str),
        axis=r.get(jd, "axis", jw, list),
        origin=r.get(jd, "origin", jw, list),
        lower=r.get(jd, "lower", jw, (int, float), optional=True),
        upper=r.get(jd, "upper", jw, (int, float), optional=True),
        parent=r.get(jd, "parent", jw, str, optional=True) or "base",
    )
    if joint.type == "revolute" and joint.upper - joint.lower > MAX_REVOLUTE_RANGE_RAD:
        raise r.fail(jw, f"a revolute range of {joint.upper - joint.lower:g} rad is more than a full turn (limits in degrees?); "
                         "a joint that turns freely is 'continuous'")
    return joint


def _read_fie(r: _Reader, d: dict, where: str) -> FunctionalElement:
    T = r.get(d, "T_obj_fie", where, list, optional=True)
    jd = r.get(d, "joint", where, dict, optional=True)
    return r.build(
        where,
        FunctionalElement,
        name=r.get(d, "name", where, str),
        label=r.get(d, "label", where, str),
        face_indices=r.array(r.get(d, "face_indices", where, dict, optional=True), f"{where}.face_indices"),
        T_obj_fie=None if T is None else np.asarray(T, dtype=np.float64),
        **_read_node_fields(r, d, where),
        joint=None if jd is None else _read_joint(r, jd, f"{where}.joint"),
    )


def _read_part(r: _Reader, d: dict, where: str) -> Part:
    joint = _read_joint(r, r.get(d, "joint", where, dict), f"{where}.joint")
    kind = r.get(d, "kind", where, str, optional=True)
    if kind is not None and kind != joint.kind:
        raise r.fail(f"{where}.kind", f"{kind!r} contradicts joint type {joint.type!r} (expected {joint.kind!r})")
    fies = _read_list(r, d, "fies", where, _read_fie)
    free = r.get(d, "free_range", where, list, optional=True)
    return r.build(
        where,
        Part,
        name=r.get(d, "name", where, str),
        label=r.get(d, "label", where, str),
        joint=joint,
        mesh=r.mesh(r.get(d, "mesh", where, str, optional=True), f"{where}.mesh"),
        fies=fies,
        free_range=None if free is None else tuple(free),
        **_read_node_fields(r, d, where),
    )


def _read_object(r: _Reader, d: dict, where: str) -> ArticulatedObject:
    T = r.get(d, "T_world_obj", where, list, optional=True)
    try:
        T_arr = np.eye(4) if T is None else np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise r.fail(f"{where}.T_world_obj", f"expected a 4x4 matrix: {exc}") from None
    parts = _read_list(r, d, "parts", where, _read_part)
    base_fies = _read_list(r, d, "base_fies", where, _read_fie)
    return r.build(
        where,
        ArticulatedObject,
        name=r.get(d, "name", where, str),
        category=r.get(d, "category", where, str),
        base_mesh=r.mesh(r.get(d, "base_mesh", where, str, optional=True), f"{where}.base_mesh"),
        parts=parts,
        base_fies=base_fies,
        T_world_obj=T_arr,
        source=r.get(d, "source", where, dict, optional=True) or {},
        **_read_node_fields(r, d, where),
    )


def scene_from_dict(data: Any, json_path: Path) -> SceneGraph:
    r = _Reader(json_path)
    if not isinstance(data, dict):
        raise r.fail("(top level)", f"expected a JSON object, got {type(data).__name__}")
    schema = data.get("schema")
    if schema != SCHEMA_NAME:
        raise r.fail("schema", f"expected {SCHEMA_NAME!r}, got {schema!r}")
    version = data.get("version")
    if isinstance(version, bool) or version not in READABLE_VERSIONS:
        raise r.fail("version", f"this FunArt reads versions {listed(READABLE_VERSIONS)}, got {version!r}")
    room = None
    rd = r.get(data, "room", "scene", dict, optional=True)
    if rd is not None:
        room = r.build(
            "room",
            Room,
            size_x_m=r.get(rd, "size_x_m", "room", (int, float)),
            size_y_m=r.get(rd, "size_y_m", "room", (int, float)),
            height_m=r.get(rd, "height_m", "room", (int, float)),
            wall_thickness_m=r.get(rd, "wall_thickness_m", "room", (int, float)),
            has_ceiling=bool(r.get(rd, "has_ceiling", "room", bool, optional=True) if "has_ceiling" in rd else True),
            origin_m=tuple(r.get(rd, "origin_m", "room", list, optional=True) or (0.0, 0.0, 0.0)),
        )
    objects = [_read_object(r, o, f"objects[{i}]") for i, o in enumerate(r.get(data, "objects", "scene", list))]
    if version == 1:
        from funart.scene.migrate import upgrade_v1_object

        objects = [r.build(f"objects[{i}]", upgrade_v1_object, o) for i, o in enumerate(objects)]
    return r.build(
        "scene",
        SceneGraph,
        name=r.get(data, "name", "scene", str),
        objects=objects,
        room=room,
        source=r.get(data, "source", "scene", dict, optional=True) or {},
        extras=r.get(data, "extras", "scene", dict, optional=True) or {},
    )


def load_scene(path: str | Path) -> SceneGraph:
    """Read a scene graph from a folder or its ``scene_graph.json``; validates every field."""
    path = Path(path)
    if path.is_dir():
        path = path / SCENE_FILE
    if not path.is_file():
        raise SceneFormatError(f"{path}: scene graph file does not exist")
    try:
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_reject_constant)
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError) as exc:
        raise SceneFormatError(f"{path}: not valid JSON: {exc}") from None
    return scene_from_dict(data, path)


def _reject_constant(name: str):
    raise ValueError(f"non-finite number {name} is not allowed")


def scene_to_json_text(scene: SceneGraph) -> str:
    """The JSON text ``write_scene`` would write (meshes and arrays not materialised)."""
    w = _Writer(Path("."))
    return json.dumps(scene_to_dict(scene, w), indent=1, default=_json_default, allow_nan=False)


