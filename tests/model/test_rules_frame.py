"""The rules' scan frame (funart.model.rules.frame): yaw and observed fronts from cells."""

import math

import numpy as np

from funart.model.rules.frame import RulesFrame, fit_frame, fit_yaw


def _box_shell(size=(40, 20, 30), back=True, yaw_deg=0.0, spacing=0.5, front=True):
    """Surface points (grid units) of an axis-aligned box's sides (front at -y), turned by yaw."""
    sx, sy, sz = size
    pts = []
    for x in np.arange(0, sx, spacing):
        for z in np.arange(0, sz, spacing):
            if front:
                pts.append((x, 0.0, z))  # front (-y)
            if back:
                pts.append((x, sy, z))
    for y in np.arange(0, sy, spacing):
        for z in np.arange(0, sz, spacing):
            pts += [(0.0, y, z), (sx, y, z)]
    p = np.asarray(pts) + np.array([30.0, 30.0, 5.0])
    a = math.radians(yaw_deg)
    c = np.array([50.0, 40.0, 0.0])
    R = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    return (p - c) @ R.T + c


def test_fit_yaw_recovers_a_turn_and_keeps_aligned_boxes():
    assert fit_yaw(_box_shell()) == 0.0
    for yaw in (-9.0, 4.5, 30.0):
        est = math.degrees(fit_yaw(_box_shell(yaw_deg=yaw)))
        assert abs(est + yaw) <= 1.0, (yaw, est)


def _open_door(yaw_deg: float, open_deg: float = 60.0, spacing: float = 0.5) -> np.ndarray:
    """A door 40 wide, 30 tall standing open by ``open_deg`` about the front-left corner of
    ``_box_shell``'s box, turned with the box by yaw."""
    t = np.arange(0, 40, spacing)
    z = np.arange(0, 30, spacing)
    a = math.radians(-open_deg)
    tt, zz = np.meshgrid(t, z)
    door = np.stack([30.0 + tt.ravel() * math.cos(a), 30.0 + tt.ravel() * math.sin(a), 5.0 + zz.ravel()], axis=1)
    c = np.array([50.0, 40.0, 0.0])
    y = math.radians(yaw_deg)
    R = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return (door - c) @ R.T + c


def test_fit_yaw_follows_the_carcass_not_a_door_standing_open():
    # a narrow carcass (front and sides 20 wide) whose open door (40 wide) is the largest board:
    # a sum of the two axes' sharpness took the door's angle; the carcass is sharp both ways
    for open_deg in (30.0, 60.0):
        for yaw in (0.0, 4.5, -9.0):
            cells = np.concatenate([_box_shell(size=(20, 20, 30), back=False, yaw_deg=yaw), _open_door(yaw, open_deg)])
            est = math.degrees(fit_yaw(cells))
            assert abs(est + yaw) <= 1.0, (open_deg, yaw, est)


def test_fit_frame_drops_the_unobserved_back():
    faces = ("-y", "+y", "-x", "+x")
    open_back = fit_frame(_box_shell(back=False, yaw_deg=6.0), faces)
    assert "+y" not in open_back.faces and "-y" in open_back.faces
    closed = fit_frame(_box_shell(back=True), faces)
    assert set(closed.faces) == set(faces)


def test_rules_frame_round_trip():
    f = RulesFrame(math.radians(8.0), (10.0, -3.0), ("-y",))
    g = np.random.default_rng(0).normal(size=(20, 3)) * 10
    assert np.allclose(f.from_rules(f.to_rules(g)), g)
    d = np.array([0.0, -1.0, 0.0])
    moved = f.from_rules(np.stack([g[0], g[0] + d]))
    assert np.allclose(f.direction_from_rules(d), moved[1] - moved[0])


def test_split_alternatives_offer_halves_of_wide_and_tall_panels():
    from funart.model.rules import GeometricConfig, Panel
    from funart.model.rules.decide import Rule, split_alternatives

    cfg = GeometricConfig()
    wide = Rule("door", "door_nohandle", 0.3, Panel(0, 39, 0, 59, 10.0, 1.0), "u0")  # 0.4 x 0.6 m at 1 cm
    alts = split_alternatives([wide], cfg, centre_u=20.0, voxel_m=0.01)
    assert all(a.alternative and a.kind == "door" for a in alts) and len(alts) == 8  # 2 side by side, 2 stacked, 4 quarters
    assert sorted((a.panel.u0, a.panel.v0) for a in alts[4:]) == [(0, 0), (0, 30), (20, 0), (20, 30)]
    left, right = alts[0].panel, alts[1].panel
    assert (left.u0, left.u1, right.u0, right.u1) == (0, 19, 20, 39) and (alts[0].hinge, alts[1].hinge) == ("u0", "u1")
    narrow = Rule("door", "door", 0.8, Panel(0, 19, 0, 29, 10.0, 1.0), "u0")  # 0.2 x 0.3 m: no halves
    assert split_alternatives([narrow], cfg, centre_u=10.0, voxel_m=0.01) == []


def test_denoised_keeps_handles_standing_out_of_a_fused_front():
    from funart.model.rules.facemap import FaceMap, behind_steps, denoised

    front = np.full((12, 12), 5.0) + np.random.default_rng(1).normal(0, 0.2, (12, 12))
    front[5:7, 6] = 7.5  # a handle: two columns 2.5 cells proud
    z = np.zeros(0, dtype=np.int64)
    fm = FaceMap("-y", front, np.zeros_like(front, bool), behind_steps(front, 0.8), z, z, z.astype(float), 0, 0, 64)
    assert np.nanmax(denoised(fm, 0.8).front) < 6.0  # the median filter alone erases it
    kept = denoised(fm, 0.8, keep_protrusions=1.0)
    assert np.allclose(kept.front[5:7, 6], 7.5) and kept.behind[5, 5] and kept.behind[5, 7]


def test_on_fused_surfaces_a_tall_panel_with_a_low_handle_is_a_door():
    from dataclasses import replace

    from funart.model.rules import GeometricConfig, Handle, Panel, rule_for_panel

    cols = np.zeros((200, 120), dtype=bool)
    cols[20:24, 55:65] = True  # a handle near the bottom, centred
    panel = Panel(0, 99, 0, 169, 10.0, 1.0, handles=[Handle(cols, "protrusion", (60.0, 22.0))])  # 1.0 x 1.7 m at 1 cm
    assert rule_for_panel(panel, GeometricConfig(), 50.0, 0.01).kind == "flap"  # mesh surfaces: unchanged
    fused = replace(GeometricConfig(), flap_max_height_ratio=GeometricConfig().noisy_flap_max_height_ratio)
    assert rule_for_panel(panel, fused, 50.0, 0.01).kind == "door"


# a knob of a FunArt-Synth drawer chest on its fused front (grid units in front of the drawer, R = 64):
# 2 x 3 columns one cell proud, with the low skirt the TSDF leaves above it
_KNOB = np.array([
    [0.01, 0.02, 0.04, 0.02, 0.03, 0.05, 0.01, 0.01],
    [0.04, 0.01, -0.16, 0.11, 0.24, 0.18, 0.02, -0.08],
    [0.04, 0.01, -0.12, 1.02, 1.03, 1.01, 0.02, 0.0],
    [0.05, 0.0, 0.0, 1.02, 1.03, 1.01, -0.06, 0.0],
    [0.07, 0.0, 0.0, 0.0, 0.02, 0.04, 0.01, 0.01],
    [0.04, -0.12, -0.17, 0.02, 0.03, 0.04, 0.03, 0.01],
])


def _knob_stack_front() -> np.ndarray:
    """A 0.5 x 0.6 m fused chest front at 1.5 cm (flat, grooves filled) with four centred knobs
    like ``_KNOB``, one per drawer."""
    front = np.full((40, 34), 5.0) + np.random.default_rng(2).uniform(-0.02, 0.02, (40, 34))
    for v in (2, 12, 22, 32):
        front[v : v + 6, 13:21] = 5.0 + _KNOB
    return front


def test_denoised_keeps_whole_knobs_one_cell_proud():
    from funart.model.rules import GeometricConfig
    from funart.model.rules.facemap import FaceMap, behind_steps, denoised

    cfg = GeometricConfig()
    front = _knob_stack_front()
    z = np.zeros(0, dtype=np.int64)
    fm = FaceMap("-y", front, np.zeros_like(front, bool), behind_steps(front, 0.8), z, z, z.astype(float), 0, 0, 64)
    kept = denoised(fm, cfg.noisy_step_vox, cfg.noisy_keep_protrusion_vox, cfg.noisy_keep_window)
    assert np.all(kept.front[4:6, 16:19] > 5.9)  # the whole knob
    ring = np.zeros_like(front, bool)
    ring[3:7, 15:20] = True
    ring[4:6, 16:19] = False
    ring[[3, 3, 6, 6], [15, 19, 15, 19]] = False  # corners: not 4-neighbours
    assert kept.behind[ring].all()  # closed: the knob is a hole in its panel
    # measured against its own 3 x 3 median at the 1-cell level, the knob's edge columns go
    old = denoised(fm, cfg.noisy_step_vox, 1.0, 3)
    assert not np.all(old.front[4:6, 16:19] > 5.9) and not old.behind[ring].all()


def test_a_fused_chest_of_flush_drawers_with_small_knobs_gives_one_drawer_per_knob():
    from funart.model.rules import GeometricConfig
    from funart.model.rules.decide import face_rules
    from funart.model.rules.facemap import FaceMap, behind_steps

    front = _knob_stack_front()
    z = np.zeros(0, dtype=np.int64)
    fm = FaceMap("-y", front, np.zeros_like(front, bool), behind_steps(front, 0.6), z, z, z.astype(float), 0, 0, 64)
    rules = [r for r in face_rules(fm, None, GeometricConfig(surface="fused", lids=False), 0.015) if not r.alternative]
    assert sorted(r.kind for r in rules) == ["drawer"] * 4
    assert sorted(r.panel.v0 for r in rules) == [0, 10, 20, 30]
