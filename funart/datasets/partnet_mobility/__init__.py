"""PartNet-Mobility importer: one dataset folder -> a metric, Z-up ``ArticulatedObject``.

Input folder (as published by SAPIEN): ``mobility.urdf`` (links, joints, visual meshes) and
``textured_objs/*.obj``, with the annotation files when present: ``mobility_v2.json`` (the same
joints, degrees), ``result.json`` (part hierarchy whose nodes name OBJ pieces, e.g. ``handle``),
``semantics.txt`` (link -> joint kind -> label), ``meta.json``. Copies that carry only the URDF
and the meshes (the busybot doors, lamps and switches) import too: labels then come from the
category and the joint types, and every missing file is a note in the import report
(``obj.extras["import_report"]``), not an error. A root folder with ``INDEX.tsv`` holds many
objects (``iter_partnet_mobility``).

The conventions (README "Conventions"): movable parts are what a robot opens; knobs, buttons,
switches and handles are FIEs, with their own joint when the source gives them one; wheels and
casters are void parts. The package, one module per concern:

- ``urdf``: mobility.urdf through yourdfpy, checked;
- ``annotations``: result.json, semantics.txt, mobility_v2.json, meta.json, INDEX.tsv;
- ``categories``: the metric size table per category and what each movable link is;
- ``bodies``: visual meshes placed in rigid bodies, each piece with its result.json node;
- ``kinematics``: joints in the object frame, the front direction, re-posing;
- ``fies``: FIE regions, labels and grasp frames;
- ``report``: the import report;
- ``loader``: ``load_partnet_mobility`` / ``iter_partnet_mobility``, which put it together.

Errors: a missing URDF or mesh, or a malformed file, raises ``InputError`` naming the file and
the field.
"""

from funart.datasets.partnet_mobility.annotations import INDEX_FILE, IndexEntry, read_index
from funart.datasets.partnet_mobility.categories import (
    DEFAULT_SIZE,
    SIZE_TABLE,
    CategorySize,
    LinkRole,
    category_label,
    fie_label,
    link_role,
    part_label,
    size_for,
)
from funart.datasets.partnet_mobility.fies import grasp_frame
from funart.datasets.partnet_mobility.loader import DATASET, iter_partnet_mobility, load_partnet_mobility
from funart.datasets.partnet_mobility.report import REPORT_KEY, ImportReport, summarise
from funart.datasets.partnet_mobility.urdf import URDF_FILE

__all__ = [
    "DATASET",
    "DEFAULT_SIZE",
    "INDEX_FILE",
    "REPORT_KEY",
    "SIZE_TABLE",
    "URDF_FILE",
    "CategorySize",
    "ImportReport",
    "IndexEntry",
    "LinkRole",
    "category_label",
    "fie_label",
    "grasp_frame",
    "iter_partnet_mobility",
    "link_role",
    "load_partnet_mobility",
    "part_label",
    "read_index",
    "size_for",
    "summarise",
]
