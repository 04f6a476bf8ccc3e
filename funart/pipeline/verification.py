"""A scene (+ its collision parts) -> MuJoCo verdicts written back: the only way to verify.

``verify`` decomposes the bodies when no collision is given (mask-only parts of predicted
objects from their O-Voxel cells, ``voxels``), builds the MuJoCo model through funart.export
(or sweeps mask-only objects on their cells, ``funart.sim_check.cells``), sweeps every joint
and writes the verdicts back into the scene (``sim_check.write_back``:
scores, resolved directions, clipped ranges). ``funart run``, ``funart check``, the accuracy
benchmark's ``--rescore-sim`` and the fusion fit on predictions all call it.
``attach_meshes`` gives mask-only bodies visible meshes for pictures and written scenes.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field

from funart.scene import SceneGraph

@dataclass
class Verification:
    """What ``verify`` found: the sweep report, the collision parts and MuJoCo model it used,
    and the write-back's changes (one line each; empty without write-back)."""

    report: object
    collision: object
    sim: object
    changes: list[str] = field(default_factory=list)


def voxels_of(predictions) -> dict:
    """Object name -> its O-Voxel cells (``ObjectVoxels``, object frame) for ``verify(voxels=...)``,
    from ``ObjectPrediction``s (those without an O-Voxel are left out)."""
    from funart.export.voxels import ObjectVoxels

    return {p.obj.name: ObjectVoxels.from_ovoxel(p.ovoxel) for p in predictions if p.ovoxel is not None}


def unobserved_of(predictions, voxels: Mapping, tsdf) -> dict:
    """Object name -> the space its map never observed, on its cells' lattice
    (``funart.sim_check.cells.unobserved_grid``), for ``verify(unknown=...)``: scanned objects'
    cell sweeps tell the space the capture saw free from the space nobody saw."""
    from funart.sim_check.cells import unobserved_grid

    def observed(points):
        return tsdf.sample(points)[1]

    return {p.obj.name: unobserved_grid(p.obj, voxels[p.obj.name], observed) for p in predictions if p.obj.name in voxels}


def attach_meshes(scene: SceneGraph, collision) -> None:
    """Give mask-only bodies of predicted objects visible meshes: the voxel surfaces of their
    cells (``collision.voxel_meshes``; for the base, the cells no part claims), so the pictures
    show them and a re-check of the written scene decomposes the same bodies."""
    from funart.scene import BASE

    for obj in scene.objects:
        for part in obj.parts:
            mesh = collision.voxel_meshes.get((obj.name, part.name))
            if part.mesh is None and mesh is not None and len(mesh.faces):
                part.mesh = mesh
        mesh = collision.voxel_meshes.get((obj.name, BASE))
        if obj.base_mesh is None and mesh is not None and len(mesh.faces):
            obj.base_mesh = mesh


def verify(
    scene: SceneGraph,
    collision=None,
    *,
    voxels: Mapping | None = None,
    unknown: Mapping | None = None,
    collision_config=None,
    cache_dir=None,
    check=None,
    obstacles: tuple = (),
    fusion=None,
    write_back: bool = True,
    clip_ranges: bool = False,
    score_ground_truth: bool = False,
    meshes: bool = False,
    progress: bool = False,
) -> Verification:
    """Sweep every joint of ``scene`` and (``write_back``) store the verdicts in it.

    The sweeps run in MuJoCo on the collision parts, or on the O-Voxel cells when every object
    is mask-only with its ``voxels`` given (``sim_check.runner.uses_cells``; ``check.engine``
    chooses otherwise); the collision parts are then only decomposed for ``meshes``.
    collision: the scene's ``SceneCollision``; None: decompose here (``collision_config``,
    default ``CollisionConfig()``; ``cache_dir`` for CoACD; ``voxels``: object name ->
    ``ObjectVoxels`` for mask-only bodies; ``unknown``: object name -> its unobserved-space grid,
    ``unobserved_of``, for cell sweeps of scanned objects). check: the ``CheckConfig`` (default: directions of
    predicted joints resolved). fusion: the ``FusionModel`` (default the shipped one).
    meshes: attach the voxel meshes of mask-only bodies (``attach_meshes``) before the check.
    """
    from funart.sim_check.runner import CheckConfig, build_world, check_scene, uses_cells
    from funart.sim_check.runner import write_back as store

    timings: dict[str, float] = {}
    check = check or CheckConfig(resolve_direction=True)
    cells = uses_cells(scene, voxels, check, tuple(obstacles))
    if collision is None and (meshes or not cells):
        from funart.export.collision import CollisionConfig, decompose_scene

        t0 = time.perf_counter()
        collision = decompose_scene(scene, collision_config or CollisionConfig(), cache_dir=cache_dir, progress=progress, voxels=voxels)
        timings["collision_s"] = time.perf_counter() - t0
    if meshes and not cells:
        attach_meshes(scene, collision)
    sim, build = build_world(scene, collision, check, tuple(obstacles), voxels=voxels, unknown=unknown)
    report = check_scene(scene, collision, check, sim=sim, progress=progress)
    if meshes and cells:  # after the cell world is built: cell sweeps take mask-only bodies
        attach_meshes(scene, collision)
    report.timings.update(build, **timings)
    changes = store(scene, report, fusion, clip_ranges=clip_ranges, score_ground_truth=score_ground_truth) if write_back else []
    return Verification(report, collision, sim, changes)


def repair(predictions, room=None, *, tsdf=None, config=None, check=None) -> list:
    """Simulation-backed joint repair (``funart.sim_check.repair``) of the predicted objects
    (``ObjectPrediction``s with O-Voxels) in place, swept on their cells in one scene (``room``:
    its room box, if known; ``tsdf``: the map of a scan, so that motion through space it never
    observed counts as no evidence, as in ``verify``). Returns the ``RepairDecision`` of every
    judged part; each object's ``extras["repair"]`` counts its repaired joints."""
    from funart.sim_check.repair import RepairConfig, repair_object
    from funart.sim_check.runner import CheckConfig, build_world

    movers = [p for p in predictions if p.ovoxel is not None and any(q.scores is not None for q in p.obj.parts)]
    if not movers:
        return []
    scene = SceneGraph("repair", [p.obj for p in movers], room=room)
    check = check or CheckConfig(resolve_direction=True, engine="cells")
    voxels = voxels_of(movers)
    unknown = None if tsdf is None else unobserved_of(movers, voxels, tsdf)
    world, _ = build_world(scene, None, check, voxels=voxels, unknown=unknown)
    decisions = []
    for p in movers:
        found = repair_object(world, p.obj, check, config or RepairConfig())
        p.obj.extras = {**p.obj.extras, "repair": {"judged": len(found), "repaired": sum(d.repaired for d in found)}}
        decisions += found
    return decisions


def repair_line(decisions: list) -> str:
    """'K of N predicted joints repaired' for a CLI summary."""
    return f"{sum(d.repaired for d in decisions)} of {len(decisions)} predicted joints repaired"
