"""Merging the decoder's parts with the geometric rules' (funart.model.ensemble)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from funart.errors import ConfigError, InputError
from funart.model.ensemble import MergeConfig, mask_iou, merge_predictions
from funart.scene import ArticulatedObject, FunctionalElement, Grounding, Joint, Part, Scores

PTS = np.random.default_rng(0).random((100, 3))


def _g(rows) -> Grounding:
    rows = np.asarray(rows)
    return Grounding.from_points(PTS[rows], mask=rows, mask_domain="ovoxel")


def _part(name: str, rows, score: float, fies=()) -> Part:
    return Part(name, "door", Joint("revolute", (0, 0, 1), (0, 0, 0), 0.0, 1.5), grounding=_g(rows), scores=Scores(predictor=score),
                fies=[FunctionalElement(f, "handle", grounding=_g(rows[:2]), scores=Scores(predictor=0.5)) for f in fies])


def _obj(parts, base_fies=(), method="decoder") -> ArticulatedObject:
    return ArticulatedObject("o", "cabinet", parts=list(parts), base_fies=list(base_fies), grounding=_g(np.arange(100)),
                             extras={"prediction": {"status": "ok", "method": method}})


def test_mask_iou():
    assert mask_iou(np.arange(10), np.arange(5, 15)) == pytest.approx(5 / 15)
    assert mask_iou(np.arange(3), np.arange(3, 6)) == 0.0
    assert mask_iou(np.array([], np.int64), np.array([], np.int64)) == 0.0


def test_disjoint_parts_of_both_sources_are_all_kept_with_weighted_decoder_scores():
    dec = _obj([_part("door0", np.arange(0, 20), 0.9, fies=["handle0"])],
               base_fies=[FunctionalElement("button0", "button", grounding=_g(np.arange(90, 95)), scores=Scores(predictor=0.4))])
    geo = _obj([_part("door0", np.arange(40, 60), 0.3, fies=["door0_handle0"])], method="geometric")
    out = merge_predictions(dec, geo, MergeConfig(decoder_weight_mesh=0.5))
    assert [p.extras["source"] for p in out.parts] == ["decoder", "geometric"]  # 0.45 > 0.3
    assert [p.name for p in out.parts] == ["door0", "door0_1"]  # the clash gets a suffix
    assert out.parts[0].scores.predictor == pytest.approx(0.45) and out.parts[1].scores.predictor == pytest.approx(0.3)
    assert [f.name for f in out.parts[0].fies] == ["handle0"] and [f.name for f in out.parts[1].fies] == ["door0_handle0"]
    assert [f.name for f in out.base_fies] == ["button0"]
    assert not any(p.extras["agreed"] for p in out.parts)
    info = out.extras["prediction"]
    assert info["method"] == "decoder+geometric" and info["num_parts"] == 2 and info["num_fies"] == 3 and info["num_from_geometric"] == 1
    assert dec.parts[0].scores.predictor == 0.9 and dec.parts[0].name == "door0"  # the inputs are left as they were


def test_the_same_part_from_both_sources_is_kept_once_with_the_noisy_or_score():
    dec = _obj([_part("door0", np.arange(0, 20), 0.6)])
    geo = _obj([_part("door0", np.arange(2, 20), 0.8, fies=["door0_handle0"])])  # IoU 0.9
    out = merge_predictions(dec, geo, MergeConfig(decoder_weight_mesh=0.5))
    assert len(out.parts) == 1
    kept = out.parts[0]
    assert kept.extras["source"] == "geometric" and kept.extras["agreed"]  # 0.8 outranks 0.3
    assert kept.scores.predictor == pytest.approx(1 - 0.2 * 0.7)
    assert [f.name for f in kept.fies] == ["door0_handle0"]  # the kept part keeps its own FIEs and mask
    np.testing.assert_array_equal(kept.grounding.mask, np.arange(2, 20))


def test_overlap_below_the_threshold_keeps_both_and_same_source_duplicates_do_not_agree():
    dec = _obj([_part("door0", np.arange(0, 20), 0.9), _part("door1", np.arange(0, 19), 0.6)])
    geo = _obj([_part("drawer0", np.arange(10, 30), 0.5)])  # IoU 1/3 with door0
    out = merge_predictions(dec, geo, MergeConfig(decoder_weight_mesh=1.0, iou_threshold=0.5))
    assert [p.name for p in out.parts] == ["door0", "drawer0"]
    assert out.parts[0].scores.predictor == pytest.approx(0.9) and not out.parts[0].extras["agreed"]
    both = merge_predictions(dec, geo, MergeConfig(decoder_weight_mesh=1.0, iou_threshold=0.3))
    assert [p.name for p in both.parts] == ["door0"] and both.parts[0].extras["agreed"]


def test_empty_inputs_and_bad_masks():
    empty = ArticulatedObject("o", "cabinet", extras={"prediction": {"status": "empty", "reason": "too few voxels"}})
    assert merge_predictions(empty, empty) is empty
    geo = _obj([_part("door0", np.arange(0, 20), 0.8)])
    out = merge_predictions(empty, geo)
    assert [p.extras["source"] for p in out.parts] == ["geometric"] and "reason" not in out.extras["prediction"]
    no_mask = _obj([Part("door0", "door", Joint("revolute", (0, 0, 1), (0, 0, 0), 0.0, 1.5), scores=Scores(predictor=0.5))])
    with pytest.raises(InputError, match="decoder part 'door0' has no O-Voxel mask"):
        merge_predictions(no_mask, geo)
    for bad in ({"decoder_weight_mesh": 0.0}, {"decoder_weight_mesh": 1.5}, {"geometric_weight_fused": True}, {"decoder_weight_fused": 0.0}, {"iou_threshold": 0.0},
                {"iou_threshold": "0.5"}):
        with pytest.raises(ConfigError, match="MergeConfig"):
            MergeConfig(**bad)


def test_rules_on_a_map_instance_predict_in_the_object_frame():
    """The TSDF route hands the methods a world-frame O-Voxel with tau in the object frame; the
    rules' joints must come out in the object frame, as on the same object voxelised there."""
    from funart.geometry import make_transform
    from funart.pipeline.methods import RulesMethod
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel
    from funart.procgen import generate_object

    mesh = generate_object("base_cabinet", 3).mesh_at()
    at_origin = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=32))
    ref = RulesMethod().predict(at_origin, "c", "cabinet", None, "mesh")
    assert ref.parts, "the rules find no part on a base cabinet"
    T = make_transform(translation=(1.5, -0.7, 0.0))
    world = mesh_to_ovoxel(mesh.copy().apply_transform(T), config=MeshToOVoxelConfig(resolution=32))
    moved = RulesMethod().predict(dataclasses.replace(world, canonical=world.canonical.in_frame(T)), "c", "cabinet", T, "mesh")
    assert [p.name for p in moved.parts] == [p.name for p in ref.parts]
    for a, b in zip(moved.parts, ref.parts):
        np.testing.assert_allclose(a.joint.origin, b.joint.origin, atol=1e-6)
        np.testing.assert_allclose(a.joint.axis, b.joint.axis, atol=1e-9)
        np.testing.assert_array_equal(a.grounding.mask, b.grounding.mask)
    np.testing.assert_allclose(moved.T_world_obj, T)


def test_on_fused_surfaces_each_source_has_its_own_weight():
    dec = _obj([_part("door0", np.arange(0, 20), 0.5)])
    geo = _obj([_part("drawer0", np.arange(40, 60), 0.8)])
    geo.extras["prediction"]["surface"] = "fused"
    out = merge_predictions(dec, geo, MergeConfig(decoder_weight_mesh=0.5, geometric_weight_fused=0.25, decoder_weight_fused=1.0))
    assert [(p.name, p.scores.predictor) for p in out.parts] == [("door0", pytest.approx(0.5)), ("drawer0", pytest.approx(0.2))]
    assert out.extras["prediction"]["surface"] == "fused"
    out = merge_predictions(dec, geo)  # defaults (fitted on real scans): the rules kept, the decoder ranked below them
    assert [(p.name, p.scores.predictor) for p in out.parts] == [("drawer0", pytest.approx(0.8)), ("door0", pytest.approx(0.05))]
    geo.extras["prediction"]["surface"] = "mesh"
    out = merge_predictions(dec, geo, MergeConfig(decoder_weight_mesh=0.5, geometric_weight_fused=0.25))
    assert [(p.name, p.scores.predictor) for p in out.parts] == [("drawer0", pytest.approx(0.8)), ("door0", pytest.approx(0.25))]


def test_min_score_applies_to_the_weighted_scores_of_parts_and_fies():
    dec = _obj([_part("door0", np.arange(0, 20), 0.45, fies=["handle0"])],
               base_fies=[FunctionalElement("button0", "button", grounding=_g(np.arange(90, 95)), scores=Scores(predictor=0.9))])
    geo = _obj([_part("drawer0", np.arange(40, 60), 0.8, fies=["drawer0_handle0"])])
    out = merge_predictions(dec, geo, MergeConfig(decoder_weight_mesh=0.5), min_score=0.25)
    # door0: 0.45 x 0.5 < 0.25 goes; its FIE with it; the base FIE keeps its 0.9 (no rule competes with it)
    assert [p.name for p in out.parts] == ["drawer0"] and [f.name for f in out.parts[0].fies] == ["drawer0_handle0"]
    assert out.parts[0].fies[0].scores.predictor == pytest.approx(0.5)  # the rules' FIEs keep their score on mesh surfaces
    assert [(f.name, f.scores.predictor) for f in out.base_fies] == [("button0", pytest.approx(0.9))]
    assert out.extras["prediction"]["num_parts"] == 1 and out.extras["prediction"]["num_fies"] == 2
    geo.extras["prediction"]["surface"] = "fused"
    fused = merge_predictions(dec, geo, MergeConfig(geometric_weight_fused=0.5, decoder_weight_fused=1.0), min_score=0.3)
    assert [p.name for p in fused.parts] == ["door0", "drawer0"]  # 0.45 and 0.8 x 0.5
    assert fused.parts[1].fies == []  # the rules' handle 0.5 x 0.5 < 0.3
