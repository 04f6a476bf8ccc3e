"""The PartNet-Mobility benchmark splits: pm-dev, pm-val, pm-extra-val and a user's pm-user.

Definitions only (``funart.eval.splits.split_definitions`` assembles them into files). pm-dev and
pm-val need a root holding the pm-val objects (``PM_HELDOUT_IDS``); any other root gets pm-user,
every object of its INDEX.tsv. pm-extra-val comes from the extra set (``PM_EXTRA_HELDOUT_IDS``).
Scanned rooms: ``funart.eval.pm_rooms``.
"""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path

from funart.errors import InputError
from funart.eval.pm_rooms import layout_rooms
from funart.eval.split_items import CaptureSpec, ObjectItem, SceneItem

SMOKE_CAPTURE = CaptureSpec(12, 160, 120)


def pm_objects(root: Path, ids: tuple[str, ...] | None = None) -> list[ObjectItem]:
    """The rows of ``root/INDEX.tsv`` (only ``ids``, in index order, when given) as GT objects."""
    from funart.datasets.partnet_mobility import category_label, read_index

    entries = read_index(root)
    return [ObjectItem(f"pm_{e.id}", "partnet-mobility", category_label(e.category), pm_id=e.id) for e in entries if ids is None or e.id in ids]


def _rooms(objects: list[ObjectItem], per_room: int, seed: int, capture: CaptureSpec, prefix: str = "pm_room") -> list[SceneItem]:
    """Every object scanned once: rooms of up to ``per_room``, the rarest categories spread first
    (round robin over the rooms), placements from ``pm_rooms.layout_rooms``."""
    counts = {c: sum(o.category == c for o in objects) for c in {o.category for o in objects}}
    spread = sorted(objects, key=lambda o: (counts[o.category], o.category))
    n_rooms = -(-len(spread) // per_room)
    groups = [[(o.pm_id, o.category) for o in spread[r::n_rooms]] for r in range(n_rooms)]
    rooms = layout_rooms(groups, seed)  # type: ignore[arg-type]
    return [SceneItem(f"{prefix}{k}", "pm-room", seed=k, capture=capture, placements=tuple(room)) for k, room in enumerate(rooms)]


def _pm_split(name: str, version: int, description: str, objects: list[ObjectItem], scenes: list[SceneItem], partnet_root: str,
              smoke_ids: tuple[str, ...]) -> dict:
    smoke_room = replace(scenes[0], id=f"{scenes[0].id}_smoke", capture=SMOKE_CAPTURE, placements=scenes[0].pm_placements[:1])
    return {
        "name": name, "version": version, "generator": {}, "description": description, "partnet_root": partnet_root,
        "objects": [asdict(o) for o in objects], "scenes": [asdict(sc) for sc in scenes],
        "smoke": {"objects": [asdict(o) for o in objects if o.pm_id in smoke_ids], "scenes": [asdict(smoke_room)]},
    }


def pm_dev(root: Path) -> dict:
    """pm-dev: all shared objects (GT-object setting) + a scanned subset, one object a room."""
    objects = pm_objects(root)
    by_cat: dict[str, list[str]] = {}
    for o in objects:
        by_cat.setdefault(o.category, []).append(o.pm_id)  # type: ignore[arg-type]
    # the scanned subset: the first object of every category, plus a second of the two largest
    scanned = [ids[0] for _, ids in sorted(by_cat.items())]
    scanned += [ids[1] for cat, ids in sorted(by_cat.items(), key=lambda kv: -len(kv[1]))[:2] if len(ids) > 1]
    scenes = [SceneItem(f"pm_room_{i}", "pm-room", seed=k, pm_id=i, capture=CaptureSpec(30, 320, 240)) for k, i in enumerate(scanned)]
    smoke = tuple(by_cat[c][0] for c in ("storage_furniture", "microwave") if c in by_cat)
    return _pm_split("pm-dev", 2, "PartNet-Mobility development objects (59 shared ids): GT objects, and a subset scanned in a small room.",
                     objects, scenes, "partnet-mobility", smoke)


# The PartNet-Mobility objects held out of every network trained here (the native SC-VAE's eval
# split and the predictor's validation set): pm-val scores models on them; training code must
# exclude them (the training recipes name this list as "pm-val").
PM_HELDOUT_IDS = ("101917", "44781", "41085", "101924", "10905", "46481", "22339", "7167", "11709", "7263",
                  "102044", "1280", "49182", "41004", "23372")
# The extra set's held-out objects (2 doors, 1 lamp, 7 switches: drawn with numpy default_rng(2026)
# per category; 9128 is kept for training because it alone has full annotations).
PM_EXTRA_HELDOUT_IDS = ("8893", "8983", "14127", "100367", "100904", "100908", "100910", "100952", "102810", "102860")


def pm_val(root: Path) -> dict:
    """pm-val: the held-out objects as GT objects, and every one of them scanned, two to a room."""
    objects = pm_objects(root, PM_HELDOUT_IDS)
    return _pm_split("pm-val", 2, "PartNet-Mobility held-out objects (15 ids no network here trains on): GT objects, and every one "
                     "scanned, two to a room, against walls and in corners at varied yaw.",
                     objects, _rooms(objects, 2, 2027, CaptureSpec(40, 320, 240)), "partnet-mobility", ("7167", "44781"))


def pm_extra_val(root: Path) -> dict:
    """pm-extra-val: the extra set's held-out objects (GT objects), all scanned, three to a room."""
    objects = pm_objects(root, PM_EXTRA_HELDOUT_IDS)
    return _pm_split("pm-extra-val", 1, "PartNet-Mobility extra set held out (2 doors, 1 lamp, 7 switches): GT objects, and every one "
                     "scanned, three to a room, switches mounted on the walls.",
                     objects, _rooms(objects, 3, 2028, CaptureSpec(40, 320, 240)), "partnet-mobility-extra", ("8893", "100904"))


def pm_user(root: Path) -> dict:
    """pm-user: a user's PartNet-Mobility root: every object as GT objects and scanned, two to a room."""
    objects = pm_objects(root)
    if not objects:
        raise InputError(f"{root / 'INDEX.tsv'}: no objects")
    return _pm_split("pm-user", 1, f"PartNet-Mobility objects of {root}: GT objects, and every one scanned, two to a room.",
                     objects, _rooms(objects, 2, 2029, CaptureSpec(40, 320, 240)), str(root.resolve()), (objects[0].pm_id,))  # type: ignore[arg-type]


def holds(root: Path, ids: tuple[str, ...]) -> bool:
    from funart.datasets.partnet_mobility import read_index

    return set(ids) <= {e.id for e in read_index(root)}


__all__ = ["PM_EXTRA_HELDOUT_IDS", "PM_HELDOUT_IDS", "holds", "pm_dev", "pm_extra_val", "pm_objects", "pm_user", "pm_val"]
