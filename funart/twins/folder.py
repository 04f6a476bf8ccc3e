"""A twin as a FunArt scene folder, its collision geometry kept as the source gave it.

``write_twin(twin, out)`` writes, atomically::

    scene_graph.json, meshes/, arrays.npz     the scene (funart.scene.io): visual meshes, FIEs
    collision/<geom>.ply                      each source collision element, object frame at rest, m
                                              (binary PLY; not convexified, not decomposed)
    collision/collision.json                  schema "funart.source_collision": per body the files and
                                              where each came from, link / joint names, warnings
    import_report.json                        warnings, not-checked joints, swept spans, convexity

``read_twin(folder)`` reads such a folder back into a ``Twin`` (``funart check FOLDER`` then
checks the source geometry, not a decomposition). ``has_source_collision(folder)`` tells the
two kinds of scene folder apart.
"""

from __future__ import annotations

import json
from pathlib import Path

import trimesh

from funart.errors import TwinFormatError
from funart.export.collision import CollisionResult, SceneCollision
from funart.export.names import hull_name
from funart.fsio import atomic_output_dir, atomic_write_bytes, atomic_write_text
from funart.twins.model import SourceGeometry, Twin, TwinWarning

COLLISION_DIR = "collision"
COLLISION_FILE = f"{COLLISION_DIR}/collision.json"
IMPORT_REPORT = "import_report.json"
SCHEMA = "funart.source_collision"
VERSION = 1


def has_source_collision(folder: str | Path) -> bool:
    return (Path(folder) / COLLISION_FILE).is_file()


def write_twin(twin: Twin, out: str | Path, convexity: dict | None = None, notes: list | None = None, also=None) -> Path:
    """Write the twin as a scene folder with its source collision geometry (module docstring).

    convexity / notes: what the import measured (geom -> Convexity, extra TwinWarnings), for
    import_report.json only; ``also(tmp)`` may add files (a preview) inside the atomic folder.
    """
    from funart.scene import write_scene

    out = Path(out)
    bodies: dict[str, list[dict]] = {}
    with atomic_output_dir(out) as tmp:
        write_scene(twin.scene, tmp)
        for (obj, body), result in twin.collision.items():
            items = bodies.setdefault(f"{obj}/{body}", [])
            for i, mesh in enumerate(result.hulls):
                name = hull_name(obj, body, i)
                rel = f"{COLLISION_DIR}/{name}.ply"
                atomic_write_bytes(tmp / rel, trimesh.exchange.ply.export_ply(mesh, encoding="binary", include_attributes=False))
                items.append({"stored": rel, **twin.geometry[name].meta()})
        meta = {
            "schema": SCHEMA, "version": VERSION, "source": str(twin.path), "format": twin.format, "bodies": bodies,
            "links": twin.links, "joints": twin.joints, "not_checked": twin.not_checked, "spans": twin.spans,
            "warnings": [w.to_dict() for w in twin.warnings],
        }
        atomic_write_text(tmp / COLLISION_FILE, json.dumps(meta, indent=1) + "\n")
        report = {
            "source": str(twin.path), "format": twin.format, "warnings": [str(w) for w in [*twin.warnings, *(notes or [])]],
            "not_checked": twin.not_checked, "spans": twin.spans,
            "convexity": {k: c.to_dict() for k, c in (convexity or {}).items()},
        }
        atomic_write_text(tmp / IMPORT_REPORT, json.dumps(report, indent=1) + "\n")
        if also is not None:
            also(tmp)
    return out


def _field(d: dict, key: str, kind: type, where: str):
    if key not in d or not isinstance(d[key], kind):
        raise TwinFormatError(f"{where}: field {key!r} missing or not a {kind.__name__}")
    return d[key]


def read_twin(folder: str | Path) -> Twin:
    """The Twin stored in a scene folder by ``write_twin``."""
    from funart.scene import load_scene

    folder = Path(folder)
    path = folder / COLLISION_FILE
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise TwinFormatError(f"{path}: cannot read the source collision index: {exc}") from None
    if not isinstance(meta, dict) or meta.get("schema") != SCHEMA or meta.get("version") != VERSION:
        raise TwinFormatError(f"{path}: expected schema {SCHEMA!r} version {VERSION}")
    scene = load_scene(folder)
    collision, geometry = SceneCollision(), {}
    known = {(o.name, b) for o in scene.objects for b in ["base", *(p.name for p in o.parts)]}
    for key, items in _field(meta, "bodies", dict, str(path)).items():
        obj, _, body = key.partition("/")
        if (obj, body) not in known:
            raise TwinFormatError(f"{path}: bodies[{key!r}]: no such body in the scene (expected OBJECT/BODY)")
        hulls = []
        for i, item in enumerate(items):
            where = f"{path}: bodies[{key!r}][{i}]"
            rel = _field(item, "stored", str, where)
            try:
                mesh = trimesh.load(folder / rel, force="mesh", process=False)
            except Exception as exc:
                raise TwinFormatError(f"{where}: cannot read {rel}: {exc}") from None
            hulls.append(mesh)
            src = {k: item.get(k) for k in ("link", "name", "kind", "file", "path", "approximation")}
            geometry[hull_name(obj, body, i)] = SourceGeometry(mesh, str(src["link"]), str(src["name"]), str(src["kind"] or "mesh"),
                                                               src["file"], src["path"], str(src["approximation"] or "convexHull"))
        collision.results[(obj, body)] = CollisionResult(hulls, "source")
    for o, b in known - set(collision.results):
        collision.results[(o, b)] = CollisionResult([], "source")
    warnings = [TwinWarning(w["code"], w["where"], w["message"]) for w in meta.get("warnings", [])]
    return Twin(folder, "folder", scene, collision, geometry, warnings, dict(meta.get("links", {})), dict(meta.get("joints", {})),
                dict(meta.get("not_checked", {})), dict(meta.get("spans", {})))
