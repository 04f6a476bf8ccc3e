"""Bar handles on fused fronts turn doors into flaps (``funart.model.rules.bars``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from _helpers import fused_face_map

from funart.model.rules import GeometricConfig, Panel
from funart.model.rules.bars import bar_flap_hinge, panel_bars
from funart.model.rules.decide import Rule, bar_flap, face_rules
from funart.model.rules.handles import Handle

VOXEL_M = 0.01  # one cell = 1 cm
PANEL = Panel(5, 54, 10, 49, 10.0, 1.0)  # 50 x 40 cells: wider than tall


def _front(rows=(), cols=(), height=0.5, seed=0) -> np.ndarray:
    """A 60 x 60 (v, u) fused front at depth 10 with a little noise; ``rows`` / ``cols``: (lo, hi)
    bands standing ``height`` in front of it across the panel."""
    rng = np.random.default_rng(seed)
    front = 10.0 + rng.normal(0.0, 0.03, (60, 60))
    for lo, hi in rows:
        front[lo : hi + 1, PANEL.u0 : PANEL.u1 + 1] += height
    for lo, hi in cols:
        front[PANEL.v0 : PANEL.v1 + 1, lo : hi + 1] += height
    return front


def _hinge(front: np.ndarray, grow: int = 0) -> str | None:
    cfg = GeometricConfig()
    return bar_flap_hinge(panel_bars(front, PANEL, cfg, VOXEL_M, grow), cfg.edge_frac)


def test_a_bar_near_the_top_or_bottom_hinges_a_flap_at_the_other_edge():
    assert _hinge(_front(rows=[(44, 46)])) == "v0"
    assert _hinge(_front(rows=[(13, 15)])) == "v1"
    # on the frame just above the panel (an inset door's bar): found within the grown box
    assert _hinge(_front(rows=[(50, 52)])) is None
    assert _hinge(_front(rows=[(50, 52)]), grow=5) == "v0"


def test_no_flap_without_a_clear_bar():
    assert _hinge(_front()) is None
    assert _hinge(_front(rows=[(28, 30)])) is None  # mid-panel: neither edge
    assert _hinge(_front(rows=[(44, 46)], height=0.1)) is None  # within the noise
    assert _hinge(_front(rows=[(30, 49)])) is None  # a raised upper half reaching the edge: a step, too tall for a handle
    assert _hinge(_front(rows=[(13, 15), (44, 46)])) is None  # a rim top and bottom
    assert _hinge(_front(rows=[(44, 46)], cols=[(50, 52)])) is None  # and an upright bar near a side: a door


def test_fused_inset_doors_with_bars_above_them_are_flaps():
    fields = ((6, 25, 20, 35), (34, 53, 20, 35))  # 20 x 16 cm fields side by side
    front = 10.0 + np.random.default_rng(1).normal(0.0, 0.03, (60, 60))
    for u0, u1, v0, v1 in fields:
        front[v0 : v1 + 1, u0 : u1 + 1] -= 0.3
    cfg = GeometricConfig(surface="fused")
    plain = sorted((r.kind, r.hinge) for r in face_rules(fused_face_map(front), None, cfg, VOXEL_M) if not r.alternative)
    assert plain == [("door", "u0"), ("door", "u1")]
    for u0, u1, _, v1 in fields:  # a bar handle on the frame above each field
        front[v1 + 2 : v1 + 5, u0 : u1 + 1] += 0.5
    rules = [r for r in face_rules(fused_face_map(front), None, cfg, VOXEL_M) if not r.alternative]
    assert sorted((r.kind, r.rule, r.hinge) for r in rules) == [("flap", "door_inset", "v0")] * 2
    off = face_rules(fused_face_map(front), None, replace(cfg, fused_bars=False), VOXEL_M)
    assert sorted(r.kind for r in off if not r.alternative) == ["door", "door"]


def test_an_upright_handle_or_a_tall_panel_keeps_the_door():
    cfg = GeometricConfig(noisy_flap_max_height_ratio=1.3)
    cfg = replace(cfg, flap_max_height_ratio=cfg.noisy_flap_max_height_ratio)
    front = _front(rows=[(44, 46)])
    door = Rule("door", "door_nohandle", 0.3, PANEL, "u0")
    assert bar_flap(door, front, cfg, VOXEL_M).kind == "flap"
    cols = np.zeros((60, 60), dtype=bool)
    cols[20:40, 50:53] = True  # 20 tall, 3 wide: a vertical bar handle near the right edge
    handled = replace(door, rule="door", handles=[Handle(cols, "protrusion", (51.5, 30.0))])
    assert bar_flap(handled, front, cfg, VOXEL_M).kind == "door"
    tall = replace(door, panel=replace(PANEL, u0=30, u1=54, v0=5, v1=49))  # 25 wide, 45 tall
    assert bar_flap(tall, front, cfg, VOXEL_M).kind == "door"
