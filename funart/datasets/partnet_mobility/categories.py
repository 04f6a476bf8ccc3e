"""What each movable URDF link is (movable part, jointed FIE or void) and how big each category is.

Conventions (README "Conventions"): knobs, buttons, switches and handles are FIEs even when the
source gives them a link and a joint of their own; the FIE keeps that joint. Wheels and casters
are void. ``link_role`` decides per movable link, in this order:

1. the link's source label: semantics.txt, else the mobility_v2.json part name, else the node
   names of its visuals (PartNet visual names are ``<node name>-<node id>``: ``switch-1``,
   ``lamp_shade-12``, ``movable_part-6``);
2. a source label naming a handle / knob / button / switch -> an FIE with that label;
3. category rules for copies without semantics (the busybot doors / switches):
   ``Switch``: every movable link is the switch's moving element -> a switch FIE;
   ``Door``: a movable link hinged on another movable link (the lever on the leaf) -> a handle
   FIE, a link hinged on the frame -> a door (sliding_door when prismatic);
4. a source label naming a wheel / caster -> void;
5. otherwise a movable part, labelled by ``part_label`` (``other`` when nothing matches, e.g. a
   faucet spout or a lamp shade swivelling on its stand: a movable part, as its URDF says).

Every role records the rule that decided it (``LinkRole.rule``) for the import report.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass
from typing import Literal

# ------------------------------------------------------------------------------------------------
# size table
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CategorySize:
    """A plausible metric size of one dimension of an object's base body at rest.

    dimension: "height" (z extent), "width" (x extent, i.e. across the front, once the front
    faces -Y) or "max" (largest side). size_m: that dimension in metres. measured_on: "base"
    (the base body, robust to parts modelled open at rest) or "object" (everything at rest, for
    categories whose base body is a small fraction of the object, e.g. faucets with a movable
    spout, lamps whose base may be only a hanging chain).
    """

    dimension: Literal["height", "width", "max"]
    size_m: float
    note: str = ""
    measured_on: Literal["base", "object"] = "base"

    def __post_init__(self) -> None:
        if self.dimension not in ("height", "width", "max"):
            raise ValueError(f"CategorySize.dimension: {self.dimension!r}, expected height / width / max")
        if not (math.isfinite(self.size_m) and self.size_m > 0):
            raise ValueError(f"CategorySize.size_m: expected a positive number of metres, got {self.size_m!r}")
        if self.measured_on not in ("base", "object"):
            raise ValueError(f"CategorySize.measured_on: {self.measured_on!r}, expected base / object")


# Keys: "<category>" (meta.json model_cat / INDEX.tsv category) or "<category>/<source folder>"
# (the first component of INDEX.tsv source_folder), the finer key winning. Sizes are typical
# European / US kitchen furniture, appliances and building fixtures.
SIZE_TABLE: dict[str, CategorySize] = {
    "Refrigerator": CategorySize("height", 1.70, "full-size fridge"),
    "Refrigerator/Fridge": CategorySize("height", 1.75, "full-size fridge"),
    "Refrigerator/MiniFridge": CategorySize("height", 0.85, "under-counter fridge"),
    "Microwave": CategorySize("width", 0.50, "countertop microwave"),
    "Oven": CategorySize("height", 0.90, "free-standing range, counter height"),
    "Oven/OvenTop": CategorySize("width", 0.60, "cooktop"),
    "Dishwasher": CategorySize("height", 0.85, "built-in dishwasher"),
    "StorageFurniture": CategorySize("height", 0.88, "base cabinet"),
    "StorageFurniture/CabinetLower": CategorySize("height", 0.88, "base cabinet"),
    "StorageFurniture/SinkBase": CategorySize("height", 0.88, "sink base cabinet"),
    "StorageFurniture/MiniFridgeBase": CategorySize("height", 0.60, "low cabinet"),
    "StorageFurniture/CabinetUpper": CategorySize("height", 0.75, "wall cabinet"),
    "StorageFurniture/CabinetAboeOven": CategorySize("width", 0.76, "cabinet above a range"),
    "StorageFurniture/CabinetTall": CategorySize("height", 1.90, "tall pantry cabinet"),
    "StorageFurniture/Cupboard": CategorySize("height", 1.80, "cupboard"),
    "Table": CategorySize("height", 0.75, "table"),
    "Table/KitchenCounter": CategorySize("height", 0.90, "kitchen counter / island"),
    "Box": CategorySize("max", 0.40, "storage box"),
    "Faucet": CategorySize("max", 0.30, "kitchen faucet (spout length or height)", "object"),
    "Door": CategorySize("max", 2.05, "interior door in its frame (largest side: the height of a single door, the width of a wide double door)"),
    "Lamp": CategorySize("height", 0.55, "table lamp, shade included", "object"),
    "Switch": CategorySize("height", 0.09, "wall switch plate (86 mm standard plates, toggle and slider switches alike)"),
}
DEFAULT_SIZE = CategorySize("max", 1.0, "unknown category: largest side 1 m")


def size_for(category: str, subcategory: str | None = None) -> CategorySize:
    """The ``SIZE_TABLE`` entry for a category (``subcategory`` = INDEX.tsv source folder)."""
    if subcategory and f"{category}/{subcategory}" in SIZE_TABLE:
        return SIZE_TABLE[f"{category}/{subcategory}"]
    return SIZE_TABLE.get(category, DEFAULT_SIZE)


# ------------------------------------------------------------------------------------------------
# labels
# ------------------------------------------------------------------------------------------------
# semantics.txt / mobility_v2.json labels -> funart part labels (exact matches first, then
# substrings). Dishwasher racks ("shelf" on a slider) pull out like drawers.
_PART_LABEL_EXACT: dict[str, str] = {
    "door": "door",
    "rotation_door": "door",
    "cabinet_door": "door",
    "sliding_door": "sliding_door",
    "drawer": "drawer",
    "drawer_box": "drawer",
    "shelf": "drawer",
    "lid": "lid",
    "rotation_lid": "lid",
    "window": "window",
}
_PART_LABEL_SUBSTR: tuple[tuple[str, str], ...] = (("drawer", "drawer"), ("door", "door"), ("lid", "lid"), ("window", "window"))
_FIE_SUBSTR: tuple[tuple[str, str], ...] = (("handle", "handle"), ("knob", "knob"), ("button", "button"), ("switch", "switch"))
_VOID_SUBSTR: tuple[tuple[str, str], ...] = (("wheel", "wheel"), ("caster", "caster"))


def part_label(source_label: str) -> str:
    """Map a PartNet-Mobility part label (``rotation_door``, ``drawer_box``) to a funart label."""
    text = source_label.strip().lower()
    if text in _PART_LABEL_EXACT:
        return _PART_LABEL_EXACT[text]
    return next((label for key, label in _PART_LABEL_SUBSTR if key in text), "other")


def fie_label(node_name: str) -> str | None:
    """FIE label of a node / link name (``handle``, ``control_button`` ...), or None."""
    text = node_name.strip().lower()
    return next((label for key, label in _FIE_SUBSTR if key in text), None)


def void_label(source_label: str) -> str | None:
    """``wheel`` / ``caster`` when the source label names one, else None."""
    text = source_label.strip().lower()
    return next((label for key, label in _VOID_SUBSTR if key in text), None)


def category_label(category: str) -> str:
    """``StorageFurniture`` -> ``storage_furniture`` (a valid funart category label)."""
    text = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", category.strip()).lower()
    text = re.sub(r"[^a-z0-9_]", "_", text).strip("_")
    if not text or not text[0].isalpha():
        text = "c_" + text if text else "other"
    return text


# ------------------------------------------------------------------------------------------------
# link roles
# ------------------------------------------------------------------------------------------------
Role = Literal["part", "fie", "void"]


@dataclass(frozen=True)
class LinkRole:
    """What one movable link becomes. label: the funart part / FIE label; source_label: the
    published label it came from ("unknown" when none); rule: which rule decided (report)."""

    role: Role
    label: str
    source_label: str
    label_from: str
    rule: str


def visual_node_name(names: list[str]) -> str:
    """The most frequent node name among a link's visuals (ties: the first), "" when none."""
    counts = Counter(n for n in names if n)
    return max(counts, key=lambda n: (counts[n], -names.index(n))) if counts else ""


def link_role(category: str, semantics_label: str, mobility_name: str, visual_names: list[str], joint_type: str,
              parent_is_movable: bool) -> LinkRole:
    """The role of one movable link (see the module docstring for the rules)."""
    for src, source_name in ((semantics_label, "semantics"), (mobility_name, "mobility_v2"), (visual_node_name(visual_names), "visual_names")):
        if src:
            source, label_from = src, source_name
            break
    else:
        source, label_from = "", "none"
    if (label := fie_label(source)) is not None:
        return LinkRole("fie", label, source, label_from, f"source label {source!r} names a {label}")
    if category == "Switch":
        return LinkRole("fie", "switch", source or "unknown", label_from, "category Switch: a movable link is the switch's moving element")
    if category == "Door" and label_from != "semantics":
        if parent_is_movable:
            return LinkRole("fie", "handle", source or "unknown", label_from, "category Door: a link hinged on the leaf is its handle")
        label = "sliding_door" if joint_type == "prismatic" else "door"
        return LinkRole("part", label, source or "unknown", label_from, "category Door: a link hinged on the frame is the leaf")
    if (label := void_label(source)) is not None:
        return LinkRole("void", label, source, label_from, f"source label {source!r} names a {label} (void)")
    label = part_label(source) if source else "other"
    return LinkRole("part", label, source or "unknown", label_from, f"source label {source!r} -> {label}" if source else "no label: other")


__all__ = [
    "DEFAULT_SIZE",
    "SIZE_TABLE",
    "CategorySize",
    "LinkRole",
    "category_label",
    "fie_label",
    "link_role",
    "part_label",
    "size_for",
    "visual_node_name",
    "void_label",
]
