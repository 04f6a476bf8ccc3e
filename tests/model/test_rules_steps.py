"""Fused panels cut where two flat levels meet (``funart.model.rules.steps``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from _helpers import fused_face_map

from funart.model.rules import GeometricConfig, Panel
from funart.model.rules.decide import face_rules
from funart.model.rules.steps import level_cuts, step_pieces

VOXEL_M = 0.01  # one cell = 1 cm
PANEL = Panel(0, 59, 0, 59, 10.0, 1.0)


def _front(proud=((0, 29),), by=0.4, dip=None, seed=0) -> np.ndarray:
    """A 60 x 60 (v, u) fused front at depth 10 with a little noise; columns ``proud`` (lo, hi)
    stand ``by`` in front; ``dip``: (lo, hi) columns 0.4 behind (an inset field's profile)."""
    rng = np.random.default_rng(seed)
    front = 10.0 + rng.normal(0.0, 0.03, (60, 60))
    for lo, hi in proud:
        front[:, lo : hi + 1] += by
    if dip is not None:
        front[5:55, dip[0] : dip[1] + 1] -= 0.4
    return front


def test_two_levels_are_cut_where_they_meet():
    assert level_cuts(np.r_[np.zeros(20), np.full(20, 0.4)], 10, 0.25, 0.3) == [20]
    cfg = GeometricConfig()
    pieces = step_pieces(_front(), PANEL, cfg, VOXEL_M)
    assert [(p.u0, p.u1, p.v0, p.v1) for p in pieces] == [(0, 29, 0, 59), (30, 59, 0, 59)]
    three = step_pieces(_front(proud=((20, 39),)), PANEL, cfg, VOXEL_M)  # a middle door standing proud
    assert [(p.u0, p.u1) for p in three] == [(0, 19), (20, 39), (40, 59)]


def test_no_cut_on_one_level_small_steps_or_narrow_dips():
    cfg = GeometricConfig()
    assert step_pieces(_front(proud=()), PANEL, cfg, VOXEL_M) == []
    assert step_pieces(_front(by=0.15), PANEL, cfg, VOXEL_M) == []  # within the noise
    # a dip 10 columns wide (a groove, a narrow field): no plateau a door wide inside it
    assert step_pieces(_front(proud=(), dip=(25, 34)), PANEL, cfg, VOXEL_M) == []
    # a ramp (a slanted front): no flat level on either side
    ramp = 10.0 + 0.03 * np.arange(60)[None, :].repeat(60, 0)
    assert step_pieces(ramp, PANEL, cfg, VOXEL_M) == []


def test_fused_face_rules_offer_the_pieces_with_their_handles():
    front = _front(proud=((0, 34),))[:40]  # a 35 x 40 cm door standing proud of a 25 cm one
    front[30:33, 12:23] += 1.5  # a bar handle centred near its top
    cfg = GeometricConfig(surface="fused")
    rules = face_rules(fused_face_map(front), None, cfg, VOXEL_M)
    steps = sorted(((r.panel.u0, r.panel.u1), r.kind, r.hinge, len(r.handles)) for r in rules if r.rule == "step")
    assert steps == [((0, 34), "flap", "v0", 1), ((35, 59), "door", "u1", 0)]
    assert all(r.alternative for r in rules if r.rule == "step")
    assert not any(r.rule == "step" for r in face_rules(fused_face_map(front), None, replace(cfg, fused_steps=False), VOXEL_M))
