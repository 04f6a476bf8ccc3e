"""Names of exported bodies, joints, geoms and files (one scheme shared by URDF, MJCF and USD).

Contract (sim_check relies on it): bodies ``{obj}__base`` and ``{obj}__{part}``; joints
``{obj}__{part}``; collision geoms ``{obj}__{body}__hull{i}``; room geoms ``room__{key}``
(``room__floor``, ``room__wall_south``...); FIE sites / frames ``{obj}__{fie}``; a jointed FIE's
link / body and joint are ``{obj}__{fie}`` too (one name per FIE, in the link and joint
namespaces; FIE and part names never clash within an object). Data-model
names already match ``[A-Za-z_][A-Za-z0-9_]*`` (valid XML names and USD prim names), so the
flattened names are valid too; ``check_unique`` catches the rare clash that flattening can make
(object ``a__b`` with part ``c`` against object ``a`` with part ``b__c``).
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from funart.errors import ExportError, listed
from funart.scene import BASE

SEP = "__"
ROOM = "room"
_VALID = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def body_name(obj: str, body: str) -> str:
    """Exported body/link name of ``body`` (a part name or "base") of object ``obj``."""
    return f"{obj}{SEP}{body}"


def joint_name(obj: str, part: str) -> str:
    return f"{obj}{SEP}{part}"


def hull_name(obj: str, body: str, i: int) -> str:
    """Collision geom / mesh / OBJ stem of hull ``i`` of a body."""
    return f"{obj}{SEP}{body}{SEP}hull{i}"


def visual_name(obj: str, body: str) -> str:
    return f"{obj}{SEP}{body}{SEP}visual"


def fie_name(obj: str, fie: str) -> str:
    return f"{obj}{SEP}{fie}"


def room_name(key: str) -> str:
    """Room geometry name, ``key`` one of ``Room.static_meshes()`` keys (floor, wall_south...)."""
    return f"{ROOM}{SEP}{key}"


def safe_name(text: str) -> str:
    """Any text as a valid XML / USD name: invalid characters -> "_", a leading digit prefixed."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", str(text)) or "unnamed"
    return out if _VALID.match(out) else f"n{out}"


def check_unique(names: Iterable[str], what: str) -> None:
    """Raise ExportError naming the duplicates (and check every name is valid)."""
    seen: dict[str, int] = {}
    for name in names:
        if not _VALID.match(name):
            raise ExportError(f"{what}: {name!r} is not a valid XML/USD name (expected [A-Za-z_][A-Za-z0-9_]*)")
        seen[name] = seen.get(name, 0) + 1
    dupes = sorted(n for n, c in seen.items() if c > 1)
    if dupes:
        raise ExportError(f"{what}: duplicate exported names {listed(dupes)} (flattened '{{obj}}{SEP}{{part}}' names clash)")


def scene_names(scene) -> list[str]:
    """Every body, FIE and room name the exporters will write for ``scene``, checked unique and valid."""
    names = []
    for obj in scene.objects:
        names.append(body_name(obj.name, BASE))
        names.extend(body_name(obj.name, p.name) for p in obj.parts)
        names.extend(fie_name(obj.name, f.name) for _, f in obj.all_fies)
    if scene.room is not None:
        names.extend(room_name(k) for k in scene.room.static_meshes())
    check_unique(names, f"scene[{scene.name}]")
    return names
