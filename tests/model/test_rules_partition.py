"""Rules on fused fronts and lids: panels cut by their handles, drawer boxes ending at their board,
lids refused over framed drawers and left out of the choice of the front."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from funart.model.rules import GeometricConfig, Panel, rule_for_panel
from funart.model.rules.decide import face_rules
from funart.model.rules.facemap import FaceMap, face_map
from funart.model.rules.handles import Handle
from funart.model.rules.masks import box_back
from funart.model.rules.partition import partition_by_handles

VOXEL_M = 0.01  # one cell = 1 cm


def _handle(shape, u0, u1, v0, v1) -> Handle:
    cols = np.zeros(shape, dtype=bool)
    cols[v0 : v1 + 1, u0 : u1 + 1] = True
    return Handle(cols, "protrusion", ((u0 + u1 + 1) / 2, (v0 + v1 + 1) / 2))


def _cabinet_panel() -> Panel:
    """A 0.6 x 0.8 m front: two doors (vertical bar handles by the centre line) under a drawer
    (a centred bar), plus a two-cell noise blob on the drawer."""
    shape = (80, 60)
    handles = [_handle(shape, 26, 27, 10, 40), _handle(shape, 32, 33, 10, 40), _handle(shape, 24, 35, 68, 69), _handle(shape, 8, 8, 70, 71)]
    return Panel(0, 59, 0, 79, 10.0, 1.0, handles)


def test_partition_cuts_one_piece_per_handle():
    pieces = partition_by_handles(_cabinet_panel())
    boxes = sorted((p.u0, p.u1, p.v0, p.v1) for p in pieces)
    assert boxes == [(0, 29, 0, 53), (0, 59, 54, 79), (30, 59, 0, 53)]  # cut mid-way between the handles
    assert all(len(p.handles) == 1 and p.depth == 10.0 for p in pieces)
    cfg = GeometricConfig()
    rules = {(p.u0, p.v0): rule_for_panel(p, cfg, 30.0, VOXEL_M) for p in pieces}
    assert (rules[(0, 0)].kind, rules[(0, 0)].hinge) == ("door", "u0")
    assert (rules[(30, 0)].kind, rules[(30, 0)].hinge) == ("door", "u1")
    assert rules[(0, 54)].kind == "drawer"


def test_partition_keeps_single_handles_and_control_strips_whole():
    shape = (80, 60)
    one = Panel(0, 59, 0, 79, 10.0, 1.0, [_handle(shape, 50, 52, 30, 50)])
    assert partition_by_handles(one) == [one]
    knobs = [_handle(shape, u, u + 3, 72, 75) for u in (5, 20, 35, 50)]
    oven = Panel(0, 59, 0, 79, 10.0, 1.0, knobs + [_handle(shape, 10, 49, 60, 61)])
    pieces = partition_by_handles(oven)
    assert len(pieces) == 2
    strip = max(pieces, key=lambda p: p.v0)
    assert len(strip.handles) == 4 and rule_for_panel(strip, GeometricConfig(), 30.0, VOXEL_M) is None


def _fused_front_cells():
    """Cells (grid units) of a closed 0.6 x 0.4 x 0.8 m cabinet whose front (-y) is one flat
    plane (no gaps: a fused surface) with the three handles of ``_cabinet_panel`` protruding."""
    pts = []
    for x in range(60):
        for z in range(80):
            pts += [(x, 5, z), (x, 45, z)]
    for y in range(5, 46):
        for z in range(80):
            pts += [(0, y, z), (59, y, z)]
        for x in range(60):
            pts += [(x, y, 0), (x, y, 79)]
    for h in _cabinet_panel().handles[:3]:
        vv, uu = np.nonzero(h.columns)
        pts += [(u, 3, v) for u, v in zip(uu, vv)]
    coords = np.unique(np.asarray(pts, dtype=np.int64), axis=0)
    return coords, coords + 0.5


def test_fused_front_gives_two_doors_and_a_drawer():
    coords, grid = _fused_front_cells()
    flags = np.zeros((len(coords), 3), dtype=bool)
    front = face_map(coords, grid, flags, 128, "-y")
    side = face_map(coords, grid, flags, 128, "+x")
    cfg = GeometricConfig(surface="fused")
    rules = [r for r in face_rules(front, side, cfg, VOXEL_M) if not r.alternative]
    got = sorted((r.kind, r.hinge) for r in rules)
    assert got == [("door", "u0"), ("door", "u1"), ("drawer", "")]
    off = [r for r in face_rules(front, side, replace(cfg, fused_partition=False), VOXEL_M) if not r.alternative]
    assert [r.kind for r in off] != [r.kind for r in rules]  # without the cut: one piece, no drawer


def test_box_back_stops_at_the_board_nearest_the_front():
    # a drawer box 40 x 10 columns: its front at depth 30, its back board at depth 15, the carcass
    # back at depth 2; the box's bottom row runs from the back board to the front
    pts = []
    for u in range(40):
        for v in range(10):
            pts += [(u, 30, v), (u, 15, v), (u, 2, v)]
        pts += [(u, d, 0) for d in range(16, 30)]
    coords = np.asarray(pts, dtype=np.int64)
    fm = FaceMap("+y", np.zeros((10, 40)), np.zeros((10, 40), bool), np.zeros((10, 40), bool), coords[:, 0], coords[:, 2],
                 coords[:, 1].astype(float) + 0.5, 0, 0, 64)
    back = float(fm.cell_depth.min())
    sel = fm.cell_depth < 28.0
    assert box_back(None, fm, sel, back) == back + 13.0 - 0.5  # the board at depth 15.5 = back + 13
    assert box_back(None, fm, np.zeros(len(coords), bool), back) == back + 1.5


def _lid_maps(framed_drawer: bool):
    """Mesh-like face maps 80 x 60 columns: a line across the front and round the side at v = 45
    (a lid's bottom edge); with ``framed_drawer`` the strip above holds a drawer outline."""
    H, W = 60, 80
    inplane = np.zeros((H, W), dtype=bool)
    inplane[45] = True
    inplane[:, 0] = inplane[:, -1] = inplane[0] = inplane[-1] = True  # silhouette
    if framed_drawer:
        inplane[47, 20:61] = inplane[58, 20:61] = True
        inplane[47:59, 20] = inplane[47:59, 60] = True
    empty = np.zeros(0, dtype=np.int64)
    mk = lambda ip: FaceMap("-y", np.zeros((H, W)), ip, np.zeros((H, W), bool), empty, empty, np.zeros(0), 0, 0, 128)  # noqa: E731
    return mk(inplane), mk(inplane.copy())


def test_lid_refused_over_a_framed_drawer():
    cfg = GeometricConfig(surface="mesh")
    lid = [r.kind for r in face_rules(*_lid_maps(False), cfg, VOXEL_M)]
    assert "lid" in lid
    table = face_rules(*_lid_maps(True), cfg, VOXEL_M)
    assert "lid" not in [r.kind for r in table] and "drawer" in [r.kind for r in table]



def test_partition_leaves_small_plates_whole():
    # a light switch: a 9 x 12 cm plate with two rockers side by side; cut, each piece would be
    # 4.5 cm wide (two spurious doors); with the metric minimum piece size the plate stays whole
    shape = (12, 9)
    plate = Panel(0, 8, 0, 11, 10.0, 1.0, [_handle(shape, 1, 3, 3, 8), _handle(shape, 5, 7, 3, 8)])
    assert len(partition_by_handles(plate)) == 2
    min_piece = GeometricConfig().min_panel_m / VOXEL_M
    assert partition_by_handles(plate, min_piece=min_piece) == [plate]
    # a cabinet front's pieces are all larger than that: the cut still happens
    assert len(partition_by_handles(_cabinet_panel(), min_piece=min_piece)) == 3


def test_opened_components_free_an_apron_from_its_legs():
    # a table seen from the front: a 60 x 15 cm apron on two 3 cm legs 45 cm long, all one flat
    # component that fills little of its box; opened by a min_panel_m square, the apron is a panel
    H, W = 60, 60
    front = np.full((H, W), np.nan)
    front[45:60, :] = 10.0
    front[:45, 0:3] = front[:45, 57:60] = 10.0
    fm = FaceMap("-y", front, np.zeros((H, W), bool), np.zeros((H, W), bool), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), 0, 0, 64)
    from funart.model.rules.panels import find_panels

    cfg = GeometricConfig(surface="fused")
    assert find_panels(fm, cfg, VOXEL_M) == []
    panels = find_panels(fm, replace(cfg, open_panels=True), VOXEL_M)
    assert [(p.u0, p.u1, p.v0, p.v1) for p in panels] == [(0, 59, 45, 59)]
