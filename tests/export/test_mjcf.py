"""MJCF via MjSpec: naming contract, welded base, joints, inertials, sites, files, atomicity."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from funart.errors import ExportError
from funart.export.collision import CollisionResult, SceneCollision
from funart.export.mjcf import build_mjspec, export_mjcf, write_mjcf
from funart.geometry import transform_points


def _contacts(model, data, qpos_by_joint):
    data.qpos[:] = 0
    for name, q in qpos_by_joint.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = q
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    return data.contact.dist[: data.ncon].copy()


def test_naming_contract_and_kinematics(room_scene, room_collision):
    model = build_mjspec(room_scene, room_collision).compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    names = {model.body(i).name for i in range(model.nbody)}
    assert {"cab__base", "cab__door", "cab__drawer", "cab__knob", "flapbox__base", "flapbox__flap"} <= names
    for obj in room_scene.objects:
        base = model.body(f"{obj.name}__base")
        assert model.body_jntnum[base.id] == 0 and model.body_parentid[base.id] == 0  # welded to the world
        np.testing.assert_allclose(data.xpos[base.id], obj.T_world_obj[:3, 3], atol=1e-9)
        for part in obj.parts:
            j = model.joint(f"{obj.name}__{part.name}")
            world_axis = obj.T_world_obj[:3, :3] @ part.joint.axis_array
            np.testing.assert_allclose(data.xaxis[j.id], world_axis, atol=1e-9)
            np.testing.assert_allclose(data.xanchor[j.id], transform_points(obj.T_world_obj, part.joint.origin_array), atol=1e-9)
            if part.joint.type == "continuous":
                assert not model.jnt_limited[j.id] and model.jnt_type[j.id] == mujoco.mjtJoint.mjJNT_HINGE
            else:
                assert model.jnt_limited[j.id]
                np.testing.assert_allclose(model.jnt_range[j.id], part.joint.limits)
            hulls = room_collision.hulls(obj.name, part.name)
            for i in range(len(hulls)):
                g = model.geom(f"{obj.name}__{part.name}__hull{i}")
                assert model.geom_bodyid[g.id] == model.body(f"{obj.name}__{part.name}").id
        for _, fie in obj.all_fies:
            site = model.site(f"{obj.name}__{fie.name}")
            np.testing.assert_allclose(data.site_xpos[site.id], transform_points(obj.T_world_obj, fie.T_obj_fie[:3, 3]), atol=1e-9)
    assert model.jnt_type[model.joint("cab__drawer").id] == mujoco.mjtJoint.mjJNT_SLIDE
    for key in ("floor", "wall_south", "wall_north", "wall_east", "wall_west", "ceiling"):
        assert model.geom_bodyid[model.geom(f"room__{key}").id] == 0
    assert (model.body_mass[1:] > 0).all()
    # without the room
    bare = build_mjspec(room_scene, room_collision, include_room=False).compile()
    assert not any(bare.geom(i).name.startswith("room__") for i in range(bare.ngeom))


def test_hull_vertices_are_in_the_object_frame(room_scene, room_collision):
    model = build_mjspec(room_scene, room_collision).compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    obj = room_scene.object("flapbox")
    hull = room_collision.hulls("flapbox", "flap")[0]
    g = model.geom("flapbox__flap__hull0").id
    # the geom's mesh is re-centred by MuJoCo; its world AABB must match the hull placed by T_world_obj
    lo = transform_points(obj.T_world_obj, hull.vertices).min(0)
    adr, n = model.mesh_vertadr[model.geom_dataid[g]], model.mesh_vertnum[model.geom_dataid[g]]
    local = model.mesh_vert[adr : adr + n]
    world = local @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
    np.testing.assert_allclose(world.min(0), lo, atol=1e-6)


def test_tight_hulls_sweep_without_false_contacts(cabinet_scene, cabinet_collision):
    model = build_mjspec(cabinet_scene, cabinet_collision, include_room=False).compile()
    data = mujoco.MjData(model)
    for name in ("cab__door", "cab__drawer"):
        lo, hi = model.jnt_range[model.joint(name).id]
        for q in np.linspace(lo, hi, 13):
            dist = _contacts(model, data, {name: q})
            assert dist.size == 0 or dist.min() > -1e-4, (name, q, dist.min())
    # and a real collision is reported: drawer pushed into the carcass back panel
    model_far = build_mjspec(cabinet_scene, cabinet_collision, include_room=False)
    model_far.joint("cab__drawer").range = [-0.1, 0.4]
    m2 = model_far.compile()
    assert _contacts(m2, mujoco.MjData(m2), {"cab__drawer": -0.05}).min() < -0.01


def test_export_writes_one_obj_per_hull_and_loads(room_scene, room_collision, tmp_path):
    out = tmp_path / "mjcf"
    result = write_mjcf(room_scene, room_collision, out)
    assert result.path == out / "scene.xml"
    objs = sorted(p.name for p in (out / "meshes").glob("*.obj"))
    n_hulls = sum(len(r.hulls) for _, r in room_collision.items())
    assert len([o for o in objs if "__hull" in o]) == n_hulls
    text = result.path.read_text()
    assert 'angle="radian"' in text and 'meshdir="meshes"' in text and str(tmp_path) not in text
    model = mujoco.MjModel.from_xml_path(str(result.path))
    assert model.njnt == 4 and model.nsite == 3  # door_handle, drawer_handle, knob_grip
    for f in (out / "meshes").glob("*hull*.obj"):
        assert len(trimesh.load(f, force="mesh").split(only_watertight=False)) == 1  # one piece per file
    assert export_mjcf(room_scene, room_collision, tmp_path / "again") == tmp_path / "again" / "scene.xml"


def test_failed_export_leaves_no_output(room_scene, room_collision, tmp_path):
    # a planar "hull" (as unfiltered CoACD output could be) makes MuJoCo's Qhull fail at compile
    planar = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]], [[0, 1, 2], [1, 3, 2], [0, 2, 1], [1, 2, 3]], process=False)
    bad = SceneCollision(dict(room_collision.results))
    bad.results[("cab", "door")] = CollisionResult([planar], "coacd")
    out = tmp_path / "mjcf"
    with pytest.raises(ExportError, match="does not compile"):
        write_mjcf(room_scene, bad, out)
    assert not out.exists() and not list(tmp_path.iterdir())
    # an existing good export is left untouched by a failed one
    write_mjcf(room_scene, room_collision, out)
    before = (out / "scene.xml").read_bytes()
    with pytest.raises(ExportError):
        write_mjcf(room_scene, bad, out)
    assert (out / "scene.xml").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mjcf"]
