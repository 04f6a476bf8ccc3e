"""Inference: filtering, propagation, tau^-1 mapping, FIE-to-part rule, labelling, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from funart.errors import ConfigError, ModelError
from funart.geometry import Canonicalization
from funart.model.config import FIE_LABEL_OFFSET, FINE_LABELS, FUNCTIONAL, NO_PART, PRISMATIC, ROTATIONAL, fine_label_index
from funart.model.assemble import assemble_object
from funart.model.decoding import InferenceConfig, StageArrays, decode_queries
from funart.model.inference import PartPredictor, degenerate_reason
from funart.model.masks import assign_fies, propagate_masks
from funart.model.labelling import LabelFrame, best_frame
from funart.model.predictor import FunArtPredictor
from funart.model.tokens import ObjectTokens
from funart.scene import load_scene, save_scene, single_object_scene

from .helpers import box_shell_points

BIG = 12.0


def test_fie_to_part_rule_at_the_threshold():
    part = np.zeros((2, 10), bool)
    part[0, :5] = True  # part 0 holds voxels 0-4
    part[1, 5:] = True
    half = np.zeros((1, 10), bool)
    half[0, 3:7] = True  # 2 of 4 in part 0, 2 of 4 in part 1: exactly 50 % -> attached (the first best)
    assert assign_fies(half, part, 0.5) == [0]
    below = np.zeros((1, 10), bool)
    below[0, [0, 1, 7, 8, 9]] = True  # 2 / 5 in part 0, 3 / 5 in part 1
    assert assign_fies(below, part, 0.5) == [1]
    assert assign_fies(below, part, 0.61) == [None]  # 60 % < 61 %: on the base
    outside = np.zeros((1, 10), bool)
    outside[0, [4, 5, 6]] = True  # 1/3 and 2/3
    assert assign_fies(outside, part[:1], 0.5) == [None]
    assert assign_fies(outside, np.zeros((0, 10), bool), 0.5) == [None]


def test_propagation_by_nearest_token():
    tokens = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    masks = np.array([[True, False]])
    voxels = np.array([[0.1, 0, 0], [0.9, 0, 0], [0.4, 0.2, 0], [2.0, 0, 0]])
    np.testing.assert_array_equal(propagate_masks(tokens, masks, voxels), [[True, False, True, False]])


def _stage_arrays(N: int, queries: list[dict]) -> StageArrays:
    K = len(queries)
    arrays = dict(
        class_logits=np.zeros((K, 4)),
        mask_logits=np.full((K, N), -BIG),
        axis=np.tile([0.0, 0.0, 1.0], (K, 1)),
        origin=np.zeros((K, 3)),
        range_centre=np.zeros(K),
        range_half_width=np.zeros(K),
        score_logits=np.full(K, BIG),
        label_logits=np.zeros((K, len(FINE_LABELS))),
    )
    for k, q in enumerate(queries):
        arrays["class_logits"][k, q["cls"]] = 8.0
        arrays["mask_logits"][k, q["tokens"]] = BIG
        for key in ("axis", "origin"):
            if key in q:
                arrays[key][k] = q[key]
        arrays["range_half_width"][k] = q.get("half", 0.0)
        arrays["score_logits"][k] = q.get("score_logit", BIG)
        if "label" in q:
            arrays["label_logits"][k, q["label"]] = 8.0
    return StageArrays(**arrays)


def _scene(N=40):
    pos = np.zeros((N, 3))
    pos[:, 0] = np.linspace(-0.5, 0.5, N)
    door, drawer, handle = np.arange(0, 15), np.arange(20, 35), np.arange(10, 14)
    queries = [
        dict(cls=ROTATIONAL, tokens=door, axis=[0, 0, -1], origin=[-0.5, -0.2, 0.1], half=0.8, label=fine_label_index(False, "door")),
        dict(cls=PRISMATIC, tokens=drawer, axis=[0, -1, 0], origin=[0.2, -0.2, 0.0], half=0.15, label=fine_label_index(False, "drawer")),
        dict(cls=FUNCTIONAL, tokens=handle, label=fine_label_index(True, "handle")),
        dict(cls=NO_PART, tokens=np.arange(36, 40)),
        dict(cls=ROTATIONAL, tokens=np.arange(36, 40), score_logit=-4.0),  # p ~ 1 x IoU 0.018: dropped
    ]
    return pos, _stage_arrays(N, queries)


def test_decode_drops_none_and_low_confidence_queries():
    _, arrays = _scene()
    preds = decode_queries(arrays)
    assert [p.query for p in sorted(preds, key=lambda p: p.query)] == [0, 1, 2]
    assert all(p.score >= InferenceConfig().min_score for p in preds)
    door = next(p for p in preds if p.query == 0)
    assert door.span == pytest.approx(1.6) and door.kind == "rotational"
    assert door.class_probs["rotational"] > 0.99


def test_duplicate_queries_are_suppressed():
    N = 20
    arrays = _stage_arrays(N, [dict(cls=ROTATIONAL, tokens=np.arange(10)), dict(cls=ROTATIONAL, tokens=np.arange(1, 10), score_logit=2.0),
                               dict(cls=FUNCTIONAL, tokens=np.arange(1, 10))])
    assert sorted(p.query for p in decode_queries(arrays)) == [0, 2]  # FIEs do not suppress parts
    assert len(decode_queries(arrays, InferenceConfig(nms_iou=None))) == 3


def test_assembly_maps_back_with_tau_inverse(tmp_path):
    pos, arrays = _scene()
    canon = Canonicalization(np.array([1.0, 2.0, 0.5]), 1 / 0.8)  # an object 0.8 m across
    preds = decode_queries(arrays)
    obj = assemble_object(preds, pos, pos, canon, "cab0", "cabinet")
    door = next(p for p in obj.parts if p.label == "door")
    drawer = next(p for p in obj.parts if p.label == "drawer")
    assert door.joint.type == "revolute" and drawer.joint.type == "prismatic"
    np.testing.assert_allclose(door.joint.origin, canon.inverse(np.array([[-0.5, -0.2, 0.1]]))[0])
    np.testing.assert_allclose(door.joint.axis, [0, 0, -1])  # directions are not mapped
    assert door.joint.limits == pytest.approx((0.0, 1.6))  # rad: unchanged
    assert drawer.joint.limits == pytest.approx((0.0, 0.3 * 0.8))  # canonical span 0.3 -> 0.24 m
    assert door.extras["range_direction"] == "unresolved" and drawer.extras["range_span_unit"] == "m"
    # the handle lies wholly in the door: an FIE of the door, with a mask in O-Voxel indices
    assert [f.label for f in door.fies] == ["handle"] and not obj.base_fies and not drawer.fies
    handle = door.fies[0]
    np.testing.assert_array_equal(handle.grounding.mask, np.arange(10, 14))
    assert handle.grounding.mask_domain == "ovoxel"
    np.testing.assert_allclose(handle.grounding.bbox_min, canon.inverse(pos[10:11])[0])
    np.testing.assert_array_equal(door.grounding.mask, np.arange(15))
    assert door.scores.predictor == pytest.approx(door.scores.class_probs["rotational"] * (1 / (1 + np.exp(-BIG))))
    assert set(door.scores.class_probs) == {"rotational", "prismatic", "functional", "none"}
    # the graph's part_of edges: object -> parts, part -> its FIE
    scene = single_object_scene(obj)
    edges = {(e.child, e.parent) for e in scene.edges()}
    assert (f"cab0/{door.name}", "cab0") in edges and (f"cab0/{door.name}/{handle.name}", f"cab0/{door.name}") in edges
    back = load_scene(save_scene(scene, tmp_path / "pred").parent)
    assert back.objects[0].parts[0].joint == obj.parts[0].joint
    assert back.is_prediction


def test_fie_straddling_two_parts_goes_to_the_base():
    N = 30
    pos = np.column_stack([np.linspace(-0.5, 0.5, N), np.zeros(N), np.zeros(N)])
    arrays = _stage_arrays(N, [dict(cls=ROTATIONAL, tokens=np.arange(0, 10)), dict(cls=ROTATIONAL, tokens=np.arange(10, 20)),
                               dict(cls=FUNCTIONAL, tokens=np.arange(7, 13), label=FIE_LABEL_OFFSET + 2)])
    obj = assemble_object(decode_queries(arrays), pos, pos, None, "o", "object")
    # 3 of the FIE's 6 voxels lie in each door: 50 % -> attached to the first best door
    assert sum(len(p.fies) for p in obj.parts) == 1
    arrays = _stage_arrays(N, [dict(cls=ROTATIONAL, tokens=np.arange(0, 10)), dict(cls=ROTATIONAL, tokens=np.arange(10, 20)),
                               dict(cls=FUNCTIONAL, tokens=np.arange(7, 14))])  # 3/7 and 4/7: neither has half
    obj = assemble_object(decode_queries(arrays), pos, pos, None, "o", "object")
    assert sum(len(p.fies) for p in obj.parts) == 1  # 4/7 >= 50 %
    arrays = _stage_arrays(N, [dict(cls=ROTATIONAL, tokens=np.arange(0, 10)), dict(cls=FUNCTIONAL, tokens=np.arange(7, 14))])
    obj = assemble_object(decode_queries(arrays), pos, pos, None, "o", "object")
    assert [f.name for f in obj.base_fies] and not obj.parts[0].fies  # 3/7 in the door: on the base


def test_labeller_gets_the_frame_where_the_mask_projects_largest():
    K = np.array([[100.0, 0, 32], [0, 100.0, 32], [0, 0, 1]])
    near = np.eye(4)
    near[:3, 3] = [0, 0, -1.0]  # camera 1 m behind the points, looking along +z
    far = np.eye(4)
    far[:3, 3] = [0, 0, -6.0]
    frames = [LabelFrame(np.zeros((64, 64, 3), np.uint8), K, far), LabelFrame(np.full((64, 64, 3), 7, np.uint8), K, near)]
    pts = np.column_stack([np.random.default_rng(0).uniform(-0.1, 0.1, (200, 2)), np.zeros(200)])
    idx, count, bbox = best_frame(pts, frames)
    assert idx == 1 and count > 100 and bbox[0] >= 20 and bbox[2] <= 44
    behind = np.eye(4)
    behind[:3, 3] = [0, 0, 1.0]  # the points are behind this camera
    assert best_frame(pts, [LabelFrame(np.zeros((64, 64, 3), np.uint8), K, behind)])[0] is None

    seen = []

    def labeller(request):
        seen.append(request)
        return "cupboard_door" if request.node_kind == "part" else "Not A Label"

    N = 40
    pos, arrays = _scene(N)
    obj = assemble_object(decode_queries(arrays), pos * 0.2, pos * 0.2, None, "o", "object", labeller=labeller, frames=frames)
    assert {p.label for p in obj.parts} == {"cupboard_door"}
    assert [f.label for p in obj.parts for f in p.fies] == ["handle"]  # invalid answer -> the head's label
    assert all(r.frame_index == 1 and r.frame is frames[1] for r in seen)
    assert {r.head_label for r in seen} == {"door", "drawer", "handle"}


def _tokens(n=300, f0_dim=8, z_dim=4, canon=None, pos=None):
    rng = np.random.default_rng(0)
    pos = box_shell_points(n) if pos is None else pos
    return ObjectTokens(rng.normal(size=(len(pos), f0_dim)), pos, rng.normal(size=(12, z_dim)), rng.uniform(-0.5, 0.5, (12, 3)), canon=canon)


def test_predictor_end_to_end_on_random_weights(tiny_cfg, tmp_path):
    torch.manual_seed(0)
    predictor = PartPredictor(FunArtPredictor(tiny_cfg), "cpu", InferenceConfig(min_score=0.0, min_mask_tokens=1))
    canon = Canonicalization(np.array([0.0, 0.0, 0.4]), 1 / 0.8)
    obj = predictor.predict(_tokens(canon=canon), "cab1", "cabinet")
    assert obj.extras["prediction"]["status"] == "ok"
    for part in obj.parts:
        assert part.grounding.mask.max() < 300 and part.joint.lower == 0.0
    save_scene(single_object_scene(obj), tmp_path / "p")


def test_inference_token_count_can_exceed_the_presets(tiny_cfg):
    torch.manual_seed(0)
    model = FunArtPredictor(tiny_cfg)
    calls = []
    model.register_forward_pre_hook(lambda m, args: calls.append(args[0].f0.shape[1]))
    for n in (None, 3 * tiny_cfg.num_surface_tokens):
        PartPredictor(model, "cpu", InferenceConfig(min_score=0.0, num_surface_tokens=n)).predict(_tokens(), "cab", "cabinet")
    assert calls == [tiny_cfg.num_surface_tokens, 3 * tiny_cfg.num_surface_tokens]
    with pytest.raises(ConfigError, match="num_surface_tokens"):
        InferenceConfig(num_surface_tokens=0)


def test_degenerate_objects_give_an_empty_labelled_result(tiny_cfg):
    predictor = PartPredictor(FunArtPredictor(tiny_cfg), "cpu")
    few = predictor.predict(_tokens(n=10), "few", "object")
    assert few.parts == [] and few.extras["prediction"]["status"] == "empty"
    assert "too few voxels" in few.extras["prediction"]["reason"]
    sheet = box_shell_points(400)
    sheet[:, 2] = 0.1  # every point in one plane
    flat = predictor.predict(_tokens(pos=sheet), "flat", "object")
    assert flat.parts == [] and "flat sheet" in flat.extras["prediction"]["reason"]
    assert degenerate_reason(box_shell_points(400), 12) is None
    with pytest.raises(ModelError, match="expects 8 / 4"):
        predictor.predict(_tokens(f0_dim=6), "wrong", "object")


def test_none_class_rank_keeps_a_part_the_class_head_hedges_on():
    arrays = _stage_arrays(20, [dict(cls=ROTATIONAL, tokens=np.arange(10))])
    logits = arrays.class_logits.copy()
    logits[0] = [1.0, -2.0, -2.0, 1.5]  # p(none) 0.59 > p(rotational) 0.36
    arrays = dataclasses.replace(arrays, class_logits=logits)
    assert decode_queries(arrays) == []  # the seed's rule drops it
    kept = decode_queries(arrays, InferenceConfig(none_class="rank"))
    assert [(p.query, p.kind) for p in kept] == [(0, "rotational")]
    assert kept[0].score == pytest.approx(kept[0].class_probs["rotational"], rel=1e-4)  # x IoU estimate ~1
    assert decode_queries(arrays, InferenceConfig(none_class="rank", min_score=0.5)) == []
    with pytest.raises(ConfigError, match="none_class"):
        InferenceConfig(none_class="argmax")


def test_inference_extras_can_each_be_turned_off():
    from funart.model.decoding import UNFILTERED

    N = 20
    arrays = _stage_arrays(N, [
        dict(cls=ROTATIONAL, tokens=np.arange(10)),
        dict(cls=ROTATIONAL, tokens=np.arange(1, 10), score_logit=2.0),  # a duplicate of query 0
        dict(cls=PRISMATIC, tokens=np.arange(12, 14)),  # a 2-token mask
        dict(cls=PRISMATIC, tokens=np.arange(15, 19), score_logit=-6.0),  # p x IoU ~ 0.0025
        dict(cls=NO_PART, tokens=np.arange(15, 19)),
    ])
    kept = lambda cfg: sorted(p.query for p in decode_queries(arrays, cfg))  # noqa: E731
    assert kept(InferenceConfig()) == [0]
    assert kept(InferenceConfig(nms_iou=None)) == [0, 1]
    assert kept(InferenceConfig(min_mask_tokens=1)) == [0, 2]
    assert kept(InferenceConfig(min_score=0.0)) == [0, 3]
    assert kept(UNFILTERED) == [0, 1, 2, 3]  # "none" queries stay out
    with pytest.raises(ConfigError, match="min_mask_tokens"):
        InferenceConfig(min_mask_tokens=0)


def test_mask_score_ranks_confident_masks_first():
    arrays = _stage_arrays(20, [dict(cls=ROTATIONAL, tokens=np.arange(0, 8), score_logit=1.0),
                                dict(cls=ROTATIONAL, tokens=np.arange(10, 18), score_logit=0.5)])
    arrays.mask_logits[0, :8] = 0.2  # query 0: a better IoU estimate but a barely-in mask (p ~ 0.55)
    order = lambda cfg: [p.query for p in decode_queries(arrays, cfg)]  # noqa: E731
    assert order(InferenceConfig(min_score=0.0)) == [0, 1]
    assert order(InferenceConfig(min_score=0.0, mask_score=True)) == [1, 0]
    with pytest.raises(ConfigError, match="mask_score"):
        InferenceConfig(mask_score=1)
