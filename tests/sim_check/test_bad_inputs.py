"""Bad inputs give clear errors (FunArtError subclasses naming the value), never a crash."""

from __future__ import annotations


import numpy as np
import pytest

from funart.errors import SceneFormatError, SimCheckError
from funart.export.collision import CollisionResult, SceneCollision
from funart.scene import Joint
from funart.sim_check.model import Obstacle, SimModel
from funart.sim_check.plan import check_motion
from funart.sim_check.runner import CheckConfig, check_scene
from funart.sim_check.sweep import SweepConfig, sweep_joint

from helpers import DOOR_HINGE, add_base, add_part, cabinet, new_spec, scene_of


def test_zero_length_axis():
    with pytest.raises(SceneFormatError, match="unit vector"):
        Joint("revolute", axis=(0.0, 0.0, 0.0), origin=DOOR_HINGE, lower=0.0, upper=1.0)
    spec = new_spec()
    base = add_base(spec, "o", [((-0.1, -0.1, 0.0), (0.1, 0.1, 0.1))])
    add_part(spec, base, "o", "p", "hinge", (0.0, 0.0, 0.0), (0, 0, 0), [((0.1, -0.1, 0.0), (0.2, 0.1, 0.1))])
    with pytest.raises(SimCheckError, match="does not compile"):
        SimModel(spec)


def test_nan_range():
    with pytest.raises(SceneFormatError, match="finite"):
        Joint("revolute", axis=(0, 0, 1), lower=float("nan"), upper=1.0)
    scene, coll = scene_of(cabinet())
    from funart.sim_check.runner import build_sim

    sim, _ = build_sim(scene, coll)
    with pytest.raises(SimCheckError, match="finite"):
        sweep_joint(sim, "cab", "door", 0.0, float("nan"))
    with pytest.raises(SimCheckError, match="target: expected a finite number"):
        check_motion(sim, "cab", "door", float("nan"))
    with pytest.raises(SimCheckError, match=r"start\['door'\]"):
        check_motion(sim, "cab", "door", 1.0, start={"door": float("inf")})


def test_bad_configs():
    with pytest.raises(SimCheckError, match="probe_m"):
        SweepConfig(probe_m=float("nan"))
    with pytest.raises(SimCheckError, match="min_step_m"):
        SweepConfig(min_step_m=0.0)
    with pytest.raises(SimCheckError, match="detach_m"):
        CheckConfig(detach_m=-1.0)
    with pytest.raises(SimCheckError, match="size"):
        Obstacle("o", "box", (0.1, float("nan"), 0.1))
    with pytest.raises(SimCheckError, match="rigid"):
        Obstacle("o", "sphere", (0.1,), np.full((4, 4), np.nan))


def test_part_without_hulls_is_skipped_not_fatal():
    scene, coll = scene_of(cabinet())
    results = dict(coll.results)
    results[("cab", "door")] = CollisionResult([], "none", ["no mesh"])
    rep = check_scene(scene, SceneCollision(results))
    assert "no collision geoms" in rep.objects[0].skipped["door"]
    assert [j.part for j in rep.joints] == ["drawer"]


def test_missing_object_and_joint():
    scene, coll = scene_of(cabinet())
    other, _ = scene_of(cabinet("other"))
    from funart.sim_check.runner import build_sim

    sim, _ = build_sim(scene, coll)
    with pytest.raises(SimCheckError, match=r"objects other are not in the MuJoCo model"):
        check_scene(other, sim=sim)
    with pytest.raises(SimCheckError, match="SceneCollision"):
        check_scene(scene)
    with pytest.raises(SimCheckError, match="no joint 'cab__nope'"):
        check_motion(sim, "cab", "nope", 1.0)


def test_model_without_collision_geoms():
    import mujoco

    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[1, 1, 1])
    with pytest.raises(SimCheckError, match="no collision geoms"):
        SimModel(spec)
