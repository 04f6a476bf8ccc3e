"""Handle-less fused fronts cut by their doors' inset fields (``funart.model.rules.insets``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from _helpers import fused_face_map

from funart.model.rules import GeometricConfig, Panel
from funart.model.rules.decide import face_rules
from funart.model.rules.insets import inset_pieces, panel_insets

VOXEL_M = 0.01  # one cell = 1 cm
FIELDS = ((6, 25, 8, 50), (34, 53, 8, 50))  # two door fields (u0, u1, v0, v1) in a 60 x 60 front


def _front(fields=FIELDS, inset=0.3, slope=0.0, seed=0) -> np.ndarray:
    """A 60 x 60 (v, u) fused front at depth 10 with a little noise, ``fields`` lying ``inset``
    behind it, tilted by ``slope`` cells per column."""
    rng = np.random.default_rng(seed)
    front = 10.0 + rng.normal(0.0, 0.03, (60, 60)) + slope * np.arange(60)[None, :]
    for u0, u1, v0, v1 in fields:
        front[v0 : v1 + 1, u0 : u1 + 1] -= inset
    return front


def _panel() -> Panel:
    return Panel(0, 59, 0, 59, 10.0, 1.0)


def test_two_fields_give_two_doors_up_to_their_frames():
    cfg = GeometricConfig()
    insets = panel_insets(_front(), _panel(), cfg, VOXEL_M)
    assert len(insets) == 2
    pieces = inset_pieces(_panel(), insets, cfg.inset_frame_m / VOXEL_M)
    boxes = sorted((p.u0, p.u1, p.v0, p.v1) for p in pieces)
    # grown by the 5 cm frame, but never past the mid-way cut at u = 30 nor the panel's edges
    assert boxes == [(1, 29, 3, 55), (30, 58, 3, 55)]
    assert all(p.depth == 10.0 and not p.handles for p in pieces)


def test_no_fields_on_flat_shallow_or_slanted_fronts():
    cfg = GeometricConfig()
    assert panel_insets(_front(fields=()), _panel(), cfg, VOXEL_M) == []
    assert panel_insets(_front(inset=0.1), _panel(), cfg, VOXEL_M) == []  # within the noise
    # a front turned by a few degrees: its low side reaches the panel's edge, no frame there
    assert panel_insets(_front(fields=(), slope=0.02), _panel(), cfg, VOXEL_M) == []
    small = ((6, 25, 8, 15), (34, 53, 8, 15))  # 8 cm tall: under inset_min_m (a rail, not a field)
    assert panel_insets(_front(fields=small), _panel(), cfg, VOXEL_M) == []


def test_one_field_keeps_the_panel_whole_and_offers_the_field_as_another_reading():
    cfg = GeometricConfig(surface="fused")
    insets = panel_insets(_front(fields=FIELDS[:1]), _panel(), cfg, VOXEL_M)
    assert len(insets) == 1
    rules = face_rules(fused_face_map(_front(fields=FIELDS[:1])), None, cfg, VOXEL_M)
    assert [r.rule for r in rules if not r.alternative] == ["door_nohandle"]
    lone = [r for r in rules if r.rule == "door_inset"]
    assert len(lone) == 1 and lone[0].alternative and (lone[0].panel.u0, lone[0].panel.u1) == (1, 30)


def test_fused_face_rules_give_two_inset_doors():
    fm = fused_face_map(_front())
    cfg = GeometricConfig(surface="fused")
    rules = [r for r in face_rules(fm, None, cfg, VOXEL_M) if not r.alternative]
    assert sorted((r.kind, r.rule, r.hinge) for r in rules) == [("door", "door_inset", "u0"), ("door", "door_inset", "u1")]
    assert all(abs(r.score - cfg.score("inset")) < 1e-9 for r in rules)
    off = [r.rule for r in face_rules(fm, None, replace(cfg, fused_insets=False), VOXEL_M) if not r.alternative]
    assert off == ["door_nohandle"]  # without the cut: one bare panel
