"""Sweeps on inline MjSpec models (the exporter's naming contract built by hand)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from funart.errors import SimCheckError
from funart.sim_check.model import SimModel
from funart.sim_check.sweep import JointProbe, SweepConfig, direction_values, refine_first_contact, sweep_joint

from helpers import add_base, add_part, add_room_box, new_spec

PLATE = ((-1.0, -0.1, -0.02), (1.0, 0.1, 0.0))
STOP = ((0.5, -0.1, 0.0), (0.52, 0.1, 0.3))


def slider_model(axis=(1.0, 0.0, 0.0), z0: float = 0.0) -> SimModel:
    """A 0.1 m cube resting on a plate (bottom at ``z0``), sliding toward a stop at x = 0.5."""
    spec = new_spec()
    base = add_base(spec, "o", [PLATE, STOP])
    add_part(spec, base, "o", "cube", "slide", axis, (0.0, 0.0, 0.05), [((-0.05, -0.05, z0), (0.05, 0.05, z0 + 0.1))])
    return SimModel(spec)


def test_slide_first_contact_partner_and_free_range():
    sim = slider_model()
    s = sweep_joint(sim, "o", "cube", -0.3, 0.6)
    # the cube's face reaches the stop at q = 0.45; it collides once 2 mm deeper
    assert s.first_contact_upper is not None
    assert s.first_contact_upper.value == pytest.approx(0.452, abs=2e-4)
    assert s.first_contact_upper.partner == "o__base" and s.first_contact_upper.partner_class == "parent"
    assert s.first_contact_lower is None
    assert s.free_range[0] == pytest.approx(-0.3) and s.free_range[1] == pytest.approx(0.452, abs=2e-4)
    assert s.free_fraction == pytest.approx((0.452 + 0.3) / 0.9, abs=1e-3)
    assert s.max_penetration_m == pytest.approx(s.penetration.max()) and s.max_penetration_m > 0.02
    assert s.max_penetration_partner == "o__base"
    # resting contact with the plate (dist 0 at rest) is subtracted: nothing collides below 0.45
    assert not s.collided[s.values < 0.449].any() and s.collided[(s.values > 0.453) & (s.values < 0.56)].all()
    assert not s.collided[s.values > 0.575].any()  # past the stop (it is 20 mm thick)
    assert np.all(np.diff(s.values) > 0) and 0.0 in s.values


def test_refine_first_contact_bisects_to_the_contact():
    sim = slider_model()
    probe = JointProbe(sim, "o", "cube", SweepConfig())
    hit = probe.evaluate(0.5)
    assert hit.collided and not probe.evaluate(0.4).collided
    for iters, tol in ((0, 0.1), (6, 0.1 / 2**6), (12, 0.1 / 2**12)):
        free, blocked, sample = refine_first_contact(probe, 0.4, 0.5, hit, iters)
        # the cube collides once it is 2 mm past the stop face at q = 0.45
        assert free <= 0.452 + 1e-6 <= blocked + 1e-6 and blocked - free == pytest.approx(tol)
        assert sample.collided and sample.penetration > probe.config.penetration_tol_m
    probe.restore()


def test_clearance_from_geom_gap():
    sim = slider_model()
    probe = sim.probe_m
    s = sweep_joint(sim, "o", "cube", 0.0, 0.445)
    # at q the stop is 0.45 - q away; the probe reports it from q = 0.45 - probe on
    near = np.argmin(np.abs(s.values - 0.445))
    assert s.clearance[near] == pytest.approx(0.45 - s.values[near], abs=1e-4)
    far = s.values < 0.45 - probe - 1e-3
    assert far.sum() > 10 and np.all(np.isinf(s.clearance[far]))  # beyond the probe: nothing reported
    assert s.min_clearance_m == pytest.approx(0.005, abs=1e-4)
    assert s.free_fraction == 1.0 and s.first_contact_upper is None


def test_rest_overlap_subtracted_but_deeper_penetration_collides():
    sim = slider_model(z0=-0.003)  # sunk 3 mm into the plate at rest
    flat = sweep_joint(sim, "o", "cube", 0.0, 0.4)
    assert flat.first_contact_upper is None and flat.free_fraction == 1.0
    a = np.array([1.0, 0.0, -0.05])
    sim = slider_model(axis=tuple(a / np.linalg.norm(a)), z0=-0.003)
    down = sweep_joint(sim, "o", "cube", 0.0, 0.4)
    # sinks 0.05 m per m of travel: 2 mm deeper than rest after q = 0.002 * |a| / 0.05
    assert down.first_contact_upper is not None
    assert down.first_contact_upper.value == pytest.approx(0.002 * np.linalg.norm(a) / 0.05, abs=1e-3)


def hinge_model() -> SimModel:
    """A 0.5 m plate hinged at the origin about +z, a room wall at y = 0.3."""
    spec = new_spec()
    base = add_base(spec, "o", [((-0.2, -0.2, -0.05), (-0.05, 0.2, 0.0))])
    add_part(spec, base, "o", "plate", "hinge", (0, 0, 1), (0, 0, 0), [((0.0, -0.01, 0.0), (0.5, 0.01, 0.3))])
    add_room_box(spec, "wall_north", (-1.0, 0.3, -0.1), (1.0, 0.4, 1.0))
    return SimModel(spec)


def test_hinge_first_contact_analytic():
    sim = hinge_model()
    s = sweep_joint(sim, "o", "plate", -0.5, 1.2)
    # far corner (0.5, 0.01) reaches y = 0.3 + 2 mm tolerance: 0.5 sin t + 0.01 cos t = 0.302
    r, phi = math.hypot(0.5, 0.01), math.atan2(0.01, 0.5)
    expected = math.asin(0.302 / r) - phi
    c = s.first_contact_upper
    assert c is not None and c.partner == "room__wall_north" and c.partner_class == "room"
    assert c.value == pytest.approx(expected, abs=2e-3)
    assert s.first_contact_lower is None
    # the farthest point travels at most max_step_m per sample
    assert s.step * s.reach_m <= SweepConfig().max_step_m + 1e-9
    assert s.reach_m == pytest.approx(math.hypot(0.5, 0.01), abs=1e-6)


def test_continuous_full_turn_and_sample_density():
    spec = new_spec()
    base = add_base(spec, "o", [((-0.2, -0.2, -0.05), (0.2, 0.2, 0.0))])
    add_part(spec, base, "o", "knob", "hinge", (0, 0, 1), (0, 0, 0), [((-0.02, -0.02, 0.001), (0.02, 0.02, 0.02))])
    sim = SimModel(spec)
    s = sweep_joint(sim, "o", "knob", -math.pi, math.pi, joint_type="continuous")
    assert s.values[0] == pytest.approx(-math.pi) and s.values[-1] == pytest.approx(math.pi)
    assert s.free_fraction == 1.0 and not s.collided.any()
    assert np.max(np.diff(s.values)) <= SweepConfig().max_step_rad + 1e-9  # small knob: the angle cap applies


def test_thin_wall_does_not_tunnel():
    spec = new_spec()
    base = add_base(spec, "o", [((0.3, -0.1, 0.0), (0.303, 0.1, 0.2))])  # a 3 mm wall
    add_part(spec, base, "o", "slab", "slide", (1, 0, 0), (0, 0, 0), [((-0.002, -0.05, 0.05), (0.002, 0.05, 0.1))])  # 4 mm thick
    sim = SimModel(spec)
    s = sweep_joint(sim, "o", "slab", 0.0, 0.6)
    assert s.step <= 0.002 + 1e-6  # half the thinnest moving hull (float32 vertices)
    assert s.first_contact_upper is not None and s.first_contact_upper.value == pytest.approx(0.3, abs=0.005)


def partner_model() -> SimModel:
    spec = new_spec()
    base = add_base(spec, "a", [((-0.3, -0.3, 0.0), (0.3, 0.3, 0.02))])
    door = add_part(spec, base, "a", "door", "hinge", (0, 0, 1), (0, 0, 0.1), [((0.0, -0.01, 0.03), (0.25, 0.01, 0.2))])
    add_part(spec, door, "a", "knob", "hinge", (1, 0, 0), (0.2, -0.04, 0.1), [((0.18, -0.04, 0.08), (0.22, -0.01, 0.12))])
    add_part(spec, base, "a", "lid", "slide", (0, 0, 1), (0, 0, 0.25), [((-0.1, 0.1, 0.03), (0.1, 0.2, 0.05))])
    add_base(spec, "b", [((0.6, -0.3, 0.0), (1.0, 0.3, 0.5))])
    add_room_box(spec, "floor", (-2.0, -2.0, -0.1), (2.0, 2.0, -0.05))
    return SimModel(spec)


def test_partner_classes():
    sim = partner_model()
    probe = JointProbe(sim, "a", "door", SweepConfig())
    names = sim.geom_names
    cls = {names[g]: int(probe.partner_class[g]) for g in range(sim.model.ngeom)}
    assert cls["a__base__hull0"] == 0  # parent
    assert cls["a__lid__hull0"] == 1  # sibling
    assert cls["b__base__hull0"] == 2  # other object
    assert cls["room__floor"] == 3
    assert cls["a__door__hull0"] == -1 and cls["a__knob__hull0"] == -1  # moving subtree
    knob = JointProbe(sim, "a", "knob", SweepConfig())
    assert int(knob.partner_class[names.index("a__door__hull0")]) == 0  # a non-static parent
    assert int(knob.partner_class[names.index("a__base__hull0")]) == 1  # the base, not the parent: sibling


def test_child_of_moving_parent_contacts_are_reported():
    sim = partner_model()
    # the knob (child of the door) turns about x through its front face and sinks into the door
    s = sweep_joint(sim, "a", "knob", 0.0, math.pi)
    assert s.first_contact_upper is not None and s.first_contact_upper.partner == "a__door"


def test_moving_subtree_carries_children():
    sim = partner_model()
    probe = JointProbe(sim, "a", "door", SweepConfig())
    assert set(sim.geom_names[g] for g in probe.moving_geoms) == {"a__door__hull0", "a__knob__hull0"}


def test_direction_values():
    v = direction_values(1.0, 0.3, 100)
    assert v[-1] == 1.0 and len(v) == 4 and np.all(np.diff(v) <= 0.3 + 1e-12)
    assert len(direction_values(0.0, 0.1, 10)) == 0
    assert len(direction_values(10.0, 0.001, 50)) == 50  # capped


def test_negated_is_an_involution():
    sim = hinge_model()
    s = sweep_joint(sim, "o", "plate", -0.5, 1.2)
    n = s.negated()
    assert n.lower == -1.2 and n.upper == 0.5
    assert n.first_contact_lower.value == pytest.approx(-s.first_contact_upper.value)
    assert n.free_range == (-s.free_range[1], -s.free_range[0])
    nn = n.negated()
    np.testing.assert_allclose(nn.values, s.values)
    np.testing.assert_array_equal(nn.collided, s.collided)


def test_bad_intervals_raise_clear_errors():
    sim = hinge_model()
    with pytest.raises(SimCheckError, match="lower limit must be a finite number"):
        sweep_joint(sim, "o", "plate", float("nan"), 1.0)
    with pytest.raises(SimCheckError, match="upper limit must be a finite number"):
        sweep_joint(sim, "o", "plate", 0.0, float("inf"))
    with pytest.raises(SimCheckError, match="lower limit 1.0 > upper limit 0.0"):
        sweep_joint(sim, "o", "plate", 1.0, 0.0)
    with pytest.raises(SimCheckError, match="no joint 'o__nope'.*o__plate"):
        sweep_joint(sim, "o", "nope", 0.0, 1.0)


def test_hinge_zone_ignores_overlaps_at_the_axis():
    """A hinge knuckle on the base overlapping the door's edge around the axis (as hinge hardware
    and coarse hulls do) must not block the door; with no hinge zone it does."""
    spec = new_spec()
    base = add_base(spec, "o", [((-0.2, -0.2, -0.05), (-0.05, 0.2, 0.0)), ((-0.012, -0.012, 0.0), (0.012, 0.012, 0.3))])
    add_part(spec, base, "o", "plate", "hinge", (0, 0, 1), (0, 0, 0), [((-0.005, -0.01, 0.0), (0.5, 0.01, 0.3))])
    sim = SimModel(spec)
    s = sweep_joint(sim, "o", "plate", 0.0, 1.5)
    assert s.first_contact_upper is None and s.free_fraction == 1.0
    s0 = sweep_joint(sim, "o", "plate", 0.0, 1.5, SweepConfig(hinge_zone_m=0.0))
    assert s0.first_contact_upper is not None and s0.first_contact_upper.value < 0.5


def _crowded_slider(memory: int | None) -> SimModel:
    """A drawer of 60 overlapping hulls inside a carcass of 60 overlapping hulls (every pair
    in contact): thousands of contacts, more than a small arena holds."""
    spec = new_spec()
    if memory is not None:
        spec.memory = memory
    carcass = [((-0.5, -0.1, 0.001 * i), (0.5, 0.1, 0.001 * i + 0.1)) for i in range(60)]
    base = add_base(spec, "o", carcass + [STOP])
    add_part(spec, base, "o", "drawer", "slide", (1.0, 0.0, 0.0), (0.0, 0.0, 0.05),
             [((-0.45, -0.09, 0.001 * i), (0.45, 0.09, 0.001 * i + 0.09)) for i in range(60)])
    return SimModel(spec)


@pytest.mark.parametrize("memory", [2 << 20, 1 << 20], ids=["contacts-dropped", "narrowphase-out-of-memory"])
def test_a_full_contact_arena_grows_instead_of_dropping_contacts(memory, tmp_path, monkeypatch, caplog):
    """With a 2 MiB arena MuJoCo keeps 1365 of the 14400 contacts and only warns; with 1 MiB its
    narrow phase fails. SimModel must recompile with a larger arena and report every contact
    (and leave no MUJOCO_LOG.TXT in the working folder)."""
    monkeypatch.chdir(tmp_path)
    roomy, small = _crowded_slider(None), _crowded_slider(memory)
    assert small.model.narena < roomy.model.narena
    with caplog.at_level("INFO", logger="funart.sim_check.model"):
        g_small, d_small = small.collide()
    g_roomy, d_roomy = roomy.collide()
    assert len(g_roomy) > 10000 and small.model.narena > memory
    assert any("arena full" in r.getMessage() for r in caplog.records)
    order = lambda g, d: sorted(zip(map(tuple, np.sort(g, axis=1)), np.round(d, 9)))
    assert order(g_small, d_small) == order(g_roomy, d_roomy)
    # a sweep on the small arena matches the roomy one sample for sample
    a, b = sweep_joint(_crowded_slider(memory), "o", "drawer", 0.0, 0.2), sweep_joint(roomy, "o", "drawer", 0.0, 0.2)
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.collided, b.collided)
    np.testing.assert_allclose(a.clearance, b.clearance)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_an_arena_past_the_limit_is_a_clear_error(monkeypatch):
    import funart.sim_check.model as model_module

    monkeypatch.setattr(model_module, "MAX_ARENA_BYTES", 2 << 20)
    sim = _crowded_slider(1 << 20)
    with pytest.raises(SimCheckError, match="more than 0 GiB of MuJoCo arena|fewer convex parts"):
        sim.collide()


def test_penetration_per_partner():
    """Every overlapping pair is kept: its overlap at rest, its deepest overlap and where, its excess."""
    sim = slider_model(z0=-0.003)  # sunk 3 mm into the plate at rest, slides into the stop at x = 0.45
    s = sweep_joint(sim, "o", "cube", 0.0, 0.6)
    pairs = {(p.geom, p.partner_geom): p for p in s.penetrations}
    plate = pairs[("o__cube__hull0", "o__base__hull0")]
    assert plate.rest_m == pytest.approx(0.003, abs=1e-6) and plate.max_m == pytest.approx(0.003, abs=1e-6) and plate.excess_m < 1e-6
    stop = pairs[("o__cube__hull0", "o__base__hull1")]
    assert stop.rest_m == 0.0 and stop.partner == "o__base" and stop.partner_class == "parent"
    assert stop.max_m == pytest.approx(stop.excess_m) and stop.max_m > 0.05 and 0.45 < stop.value < 0.6
    # per partner body: the deepest pair, with the largest rest overlap of that body's pairs
    [base] = s.partners()
    assert base.partner == "o__base" and base.max_m == stop.max_m and base.rest_m == pytest.approx(0.003, abs=1e-6)
    assert s.to_dict()["partners"][0]["max_m"] == stop.max_m
    # expressed for the opposite axis, the values flip with the sweep
    assert s.negated().partners()[0].value == -stop.value


def _door_by_a_post(thickness: float, post) -> SimModel:
    """A 0.5 m door of the given thickness hinged about z at the origin (it opens toward +y),
    and a post on the base behind it (``post`` = (lo, hi))."""
    spec = new_spec()
    base = add_base(spec, "o", [((-0.3, -0.3, -0.05), (0.6, 0.3, -0.01)), post])
    add_part(spec, base, "o", "door", "hinge", (0, 0, 1), (0, 0, 0), [((0.005, -thickness, 0.0), (0.5, 0.0, 0.3))])
    return SimModel(spec)


def test_the_hinge_zone_grows_to_the_part_thickness():
    """A post 2.5-4 cm from the axis: a 6 cm thick door turns past it within its own thickness of
    the hinge line (the zone is 5 cm, a tenth of its reach); a 1 cm plate has the 2 cm zone and is
    blocked; a post 30 cm out blocks the thick door too."""
    near = ((0.025, 0.001, 0.0), (0.035, 0.02, 0.3))
    thick = sweep_joint(_door_by_a_post(0.06, near), "o", "door", 0.0, 1.5)
    assert thick.first_contact_upper is None and thick.free_fraction == 1.0
    thin = sweep_joint(_door_by_a_post(0.01, near), "o", "door", 0.0, 1.5)
    assert thin.first_contact_upper is not None and thin.first_contact_upper.value < 0.2
    far = sweep_joint(_door_by_a_post(0.06, ((0.3, 0.05, 0.0), (0.32, 0.07, 0.3))), "o", "door", 0.0, 1.5)
    assert far.first_contact_upper is not None and far.first_contact_upper.value < 0.3


def _rails_and_plate(rail_b_top: float):
    """A plate sunk 10 mm into the top of a rail at rest, sliding out over a second rail whose
    top is at ``rail_b_top`` (the plate's bottom is at z = 0.09), through the exporter."""
    import trimesh

    from funart.export.collision import CollisionConfig, decompose_scene
    from funart.export.fixtures import box
    from funart.scene import ArticulatedObject, Joint, Part, single_object_scene
    from funart.sim_check.runner import CheckConfig, build_sim

    rails = trimesh.util.concatenate([box((-0.3, -0.2, 0.0), (0.3, -0.18, 0.1)), box((-0.3, -0.28, 0.0), (0.3, -0.26, rail_b_top))])
    plate = box((-0.2, -0.2, 0.09), (0.2, 0.1, 0.2))
    slide = Joint("prismatic", axis=(0.0, -1.0, 0.0), origin=(0.0, 0.0, 0.1), lower=0.0, upper=0.2)
    obj = ArticulatedObject("o", "table", base_mesh=rails, parts=[Part("drawer", "drawer", slide, mesh=plate)])
    scene = single_object_scene(obj)
    collision = decompose_scene(scene, CollisionConfig(), progress=False)
    sim, _ = build_sim(scene, collision, CheckConfig(include_room=False))
    return collision, sim


def test_an_authored_rest_overlap_is_discounted_against_the_same_bodies():
    """The trimmed rest overlap (10 mm; the trim cuts the plate's front off the rail) is the
    meshes' precision: the plate sliding over the rails 10 mm deep is the same interference, not
    a blockage; a rail reaching 30 mm into it still blocks it."""
    collision, sim = _rails_and_plate(0.1)
    assert collision.results[("o", "drawer")].rest_overlap_m["base"] == pytest.approx(0.01, abs=1e-6)
    assert sim.rest_overlap_m[sim.body_id("o__drawer"), sim.body_id("o__base")] == pytest.approx(0.01, abs=1e-6)
    s = sweep_joint(sim, "o", "drawer", 0.0, 0.2)
    assert s.first_contact_upper is None and s.free_fraction == 1.0
    sim.rest_overlap_m[:] = 0.0  # without it the trimmed plate's front meets the first rail at once
    s = sweep_joint(sim, "o", "drawer", 0.0, 0.2)
    assert s.first_contact_upper is not None and s.first_contact_upper.value < 0.005
    _, sim = _rails_and_plate(0.12)  # the second rail reaches 30 mm into the plate: deeper than authored
    s = sweep_joint(sim, "o", "drawer", 0.0, 0.2)
    assert s.first_contact_upper is not None and s.first_contact_upper.partner == "o__base"
    # the front (y = -0.18) reaches the rail (y = -0.26) at 0.08 and is 12 mm in (10 authored + 2 tolerance) at 0.092
    assert s.first_contact_upper.value == pytest.approx(0.092, abs=0.003)
    capped = sweep_joint(sim, "o", "drawer", 0.0, 0.2, SweepConfig(authored_overlap_max_m=0.0))
    assert capped.first_contact_upper.value < 0.005
