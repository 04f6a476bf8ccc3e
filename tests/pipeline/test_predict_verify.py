"""``funart.pipeline``: map instances -> predictions in world-aligned object frames, and
``verify`` from a scene (+ collision) to verdicts written back."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from funart.errors import FunArtError
from funart.geometry import make_transform
from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel
from funart.pipeline import RulesMethod, predict_instances, predict_ovoxel, verify, voxels_of, world_aligned_frame
from funart.procgen import generate_object
from funart.scene import SceneGraph


@pytest.fixture(scope="module")
def cabinet():
    return generate_object("base_cabinet", 3, name="cab")


def test_a_map_instance_is_predicted_in_its_world_aligned_frame(cabinet):
    """The same object voxelised at the origin and placed in the world (as a map instance) gives
    the same parts, with joints in the instance's footprint-centred frame."""
    mesh = cabinet.mesh_at()
    T = make_transform(translation=(1.5, -0.7, 0.2))
    world = mesh_to_ovoxel(mesh.copy().apply_transform(T), config=MeshToOVoxelConfig(resolution=32))
    inst = SimpleNamespace(points_world=np.asarray(mesh.copy().apply_transform(T).vertices), instance_id=7, gt_name="cab")
    [pred] = predict_instances(RulesMethod(), [inst], [world])
    T_obj = world_aligned_frame(inst.points_world)
    np.testing.assert_allclose(pred.obj.T_world_obj, T_obj)
    assert pred.instance is inst and pred.obj.name == "obj0" and pred.obj.parts
    # the returned O-Voxel's tau is in the object frame: its cells lie on the object there
    centres_obj = voxels_of([pred])["obj0"].centres
    lo, hi = mesh.bounds
    offset = T[:3, 3] - T_obj[:3, 3]  # the object frame's origin is the footprint centre, not the mesh origin
    assert np.all(centres_obj.min(0) >= lo + offset - 0.05) and np.all(centres_obj.max(0) <= hi + offset + 0.05)
    at_origin = predict_ovoxel(RulesMethod(), mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=32)), "ref", "cabinet", surface="fused").obj
    assert [p.name for p in pred.obj.parts] == [p.name for p in at_origin.parts]


def test_a_failing_instance_is_recorded_or_raised(cabinet):
    class Broken:
        name = "broken"

        def predict(self, *a, **k):
            raise FunArtError("no prediction for you")

    ov = mesh_to_ovoxel(cabinet.mesh_at(), config=MeshToOVoxelConfig(resolution=16))
    inst = SimpleNamespace(points_world=np.asarray(cabinet.mesh_at().vertices))
    with pytest.raises(FunArtError, match="no prediction"):
        predict_instances(Broken(), [inst], [ov])
    errors: list[str] = []
    [pred] = predict_instances(Broken(), [inst], [ov], names=["thing"], errors=errors)
    assert errors == ["thing: broken: no prediction for you"] and not pred.obj.parts
    assert pred.obj.extras["prediction"]["status"] == "empty"


def test_verify_sweeps_and_writes_back_only_when_asked(cabinet):
    from funart.export.collision import FAST_CONFIG

    pred = predict_ovoxel(RulesMethod(), mesh_to_ovoxel(cabinet.mesh_at(), config=MeshToOVoxelConfig(resolution=32)), "cab", "cabinet",
                          surface="mesh")
    assert pred.obj.parts and all(p.mesh is None for p in pred.obj.parts)  # mask-only parts
    scene = SceneGraph("s", [pred.obj])
    dry = verify(scene, voxels=voxels_of([pred]), collision_config=FAST_CONFIG, write_back=False)
    assert dry.changes == [] and len(dry.report.joints) == len(pred.obj.parts)
    # mask-only parts with their cells: swept on the cells, nothing decomposed
    assert dry.report.model["engine"] == "cells" and dry.collision is None and "collision_s" not in dry.report.timings
    assert all(p.scores.simulation is None for p in pred.obj.parts)
    found = verify(scene, voxels=voxels_of([pred]), collision_config=FAST_CONFIG, write_back=True, meshes=True)
    assert found.report.model["engine"] == "cells" and "collision_s" in found.report.timings and found.changes
    assert all(p.scores.simulation is not None and "sim_check" in p.extras for p in pred.obj.parts)
    assert all(p.mesh is not None for p in pred.obj.parts)  # attached from the cells for pictures / a written scene
    hulls = verify(scene, found.collision, write_back=False)  # bodies with meshes: MuJoCo on the collision parts
    assert hulls.report.model["engine"] == "mujoco" and hulls.collision is found.collision


def test_instances_advance_a_progress_bar_on_a_terminal(cabinet, terminal):
    mesh = cabinet.mesh_at()
    ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=16))
    insts = [SimpleNamespace(points_world=np.asarray(mesh.vertices)) for _ in range(2)]
    predict_instances(RulesMethod(), insts, [ov, ov], names=["a", "b"])
    assert terminal.text() == ""
    predict_instances(RulesMethod(), insts, [ov, ov], names=["a", "b"], progress=True)
    assert "predict" in terminal.text() and "2/2" in terminal.text()
