"""The real data path: procgen object -> O-Voxel -> GT labels / backbone features -> examples and
predictions, and the ``funart predict`` command end to end (tiny random SC-VAE and predictor)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from funart.cli import main
from funart.model.checkpoint import save_weights
from funart.model.config import FUNCTIONAL, PRISMATIC, ROTATIONAL, get_preset
from funart.model.predictor import FunArtPredictor
from funart.procgen import generate_object
from funart.scene import load_scene, save_scene, single_object_scene
from funart.train.build import instances_from_labels

backbone = pytest.importorskip("funart.backbone")


@pytest.fixture(scope="module")
def cabinet():
    return generate_object("base_cabinet", 0, name="cab0")


@pytest.fixture(scope="module")
def ovoxel_and_labels(cabinet):
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel, transfer_labels

    ov = mesh_to_ovoxel(cabinet.mesh_at(), config=MeshToOVoxelConfig(resolution=32))
    return ov, transfer_labels(ov, cabinet, 2 * ov.voxel_size_m)


def test_instances_from_voxel_labels(cabinet, ovoxel_and_labels):
    ov, labels = ovoxel_and_labels
    inst, part_instance, fie_instance = instances_from_labels(cabinet, labels.part, labels.fie, ov.canonical)
    movable = [p for p in cabinet.parts if p.kind != "fixed"]
    assert inst.num_instances == len(movable) + len(cabinet.all_fies)
    canon = ov.canonical
    for g, part in enumerate(movable):
        assert inst.classes[g] == (ROTATIONAL if part.kind == "rotational" else PRISMATIC)
        np.testing.assert_allclose(inst.axis[g], part.joint.axis, atol=1e-6)
        np.testing.assert_allclose(inst.origin[g], canon.forward(part.joint.origin_array[None])[0], atol=1e-6)
        scale = canon.scale if part.joint.type == "prismatic" else 1.0  # lengths scale by s, angles do not
        np.testing.assert_allclose(inst.limits[g], np.array(part.joint.limits) * scale, rtol=1e-6)
        np.testing.assert_array_equal(part_instance == g, labels.part == cabinet.parts.index(part) + 1)
    assert (inst.classes[len(movable):] == FUNCTIONAL).all()
    # every FIE voxel on a movable part is also a voxel of that part's instance
    for k, (owner, _) in enumerate(cabinet.all_fies):
        rows = fie_instance == len(movable) + k
        if owner is not None and owner.kind != "fixed" and rows.any():
            assert (part_instance[rows] == movable.index(owner)).all()


def test_instances_follow_the_conventions():
    """A dishwasher's buttons are functional queries (with their own joint), never movable; a
    wheel added to it is no instance at all."""
    import trimesh

    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel, transfer_labels
    from funart.scene import ArticulatedObject, Joint, Part

    dw = generate_object("dishwasher", 0, name="dw")
    wheel = Part("wheel0", "wheel", Joint("continuous", (1, 0, 0), (0.0, 0.0, 0.02)), mesh=trimesh.creation.box((0.02, 0.04, 0.04)))
    obj = ArticulatedObject("dw", dw.category, dw.base_mesh, [*dw.parts, wheel], dw.base_fies)
    ov = mesh_to_ovoxel(obj.mesh_at(), config=MeshToOVoxelConfig(resolution=32))
    labels = transfer_labels(ov, obj, 2 * ov.voxel_size_m)
    inst, part_instance, _ = instances_from_labels(obj, labels.part, labels.fie, ov.canonical)
    buttons = [f for _, f in obj.jointed_fies]
    assert buttons and all(f.label == "button" for f in buttons)
    assert inst.num_instances == len(obj.movable_parts) + len(obj.all_fies) == 1 + len(obj.all_fies)
    assert list(inst.classes) == [ROTATIONAL] + [FUNCTIONAL] * len(obj.all_fies)
    assert (part_instance[labels.part == len(obj.parts)] == -1).all()  # the wheel's cells are no part


def test_build_example_and_predict_object(cabinet):
    from funart.backbone import FeatureExtractor, backbone_from_modules, build_decoder, build_encoder
    from funart.model.inference import InferenceConfig, PartPredictor
    from funart.backbone.scvae_config import tiny_configs
    from funart.pipeline.methods import DecoderMethod
    from funart.pipeline.predict import predict_object
    from funart.train.build import build_example
    from funart.train.data import prepare_example

    torch.manual_seed(0)
    enc_cfg, dec_cfg = tiny_configs()
    fx = FeatureExtractor(backbone_from_modules(build_encoder(enc_cfg), build_decoder(dec_cfg)))
    ex = build_example(cabinet, fx, resolution=32)
    cfg = get_preset("tiny")
    assert ex.tokens.f0.shape[1] == cfg.f0_dim and ex.tokens.z.shape[1] == cfg.z_dim
    assert ex.tokens.canon is not None and (ex.part_instance >= 0).any()
    prep = prepare_example(ex, cfg)
    assert prep.targets.num_instances >= 1
    predictor = PartPredictor(FunArtPredictor(cfg), "cpu", InferenceConfig(min_score=0.0, min_mask_tokens=1))
    pred = predict_object(DecoderMethod(predictor, fx), cabinet, resolution=32)
    assert pred.obj.name == "cab0" and pred.obj.category == cabinet.category
    for part in pred.obj.parts:
        assert part.grounding.mask.max() < len(pred.ovoxel)
        lo, hi = cabinet.bounds()
        assert np.all(np.asarray(part.grounding.bbox_min) >= lo - 0.05) and np.all(np.asarray(part.grounding.bbox_max) <= hi + 0.05)


def _write_backbone(folder):
    from funart.backbone.vae_checkpoint import export_random_tiny

    export_random_tiny(folder)


def test_predict_command_end_to_end(cabinet, tmp_path, capsys):
    scene_dir = tmp_path / "scenes" / "cab"
    save_scene(single_object_scene(cabinet, "cab_scene"), scene_dir)
    torch.manual_seed(0)
    weights = save_weights(FunArtPredictor(get_preset("tiny")), tmp_path / "tiny.safetensors")
    _write_backbone(tmp_path / "bb")
    common = ["--weights", str(weights), "--preset", "tiny", "--backbone", str(tmp_path / "bb"), "--resolution", "32", "--device", "cpu"]
    assert main(["predict", str(scene_dir), "--out", str(tmp_path / "out"), *common, "--min-score", "0"]) == 0
    pred = load_scene(tmp_path / "out")
    obj = pred.objects[0]
    assert pred.name == "cab_scene" and obj.name == "cab0" and pred.is_prediction
    # by default the geometric rules' parts are merged in (funart.model.ensemble); --decoder-only leaves them out
    assert obj.extras["prediction"]["method"] == "decoder+geometric"
    assert {p.extras["source"] for p in obj.parts} == {"decoder", "geometric"}
    assert main(["predict", str(scene_dir), "--out", str(tmp_path / "dec"), *common, "--min-score", "0", "--decoder-only"]) == 0
    alone = load_scene(tmp_path / "dec").objects[0]
    assert alone.parts and not any("source" in p.extras for p in alone.parts) and "method" not in alone.extras["prediction"]
    # the decoder alone pools its masks over superpoints, the merge reads the nearest-token masks: same queries, other masks
    assert alone.extras["prediction"]["superpoints"] > 1 and "superpoints" not in obj.extras["prediction"]
    alone_queries = {p.extras["query"] for p in alone.parts}
    assert all(p.extras["query"] in alone_queries for p in obj.parts if p.extras["source"] == "decoder")
    from funart.ovoxel import read_ovoxel

    ov = read_ovoxel(tmp_path / "out" / obj.extras["prediction"]["ovoxel"])
    assert obj.grounding.mask.max() == len(ov) - 1
    from funart.export.voxels import ObjectVoxels

    cells = ObjectVoxels.from_ovoxel(ov).centres  # the stored O-Voxel lies on the object, in its frame
    lo, hi = cabinet.mesh_at().bounds
    assert np.all(cells >= lo - ov.voxel_size_m) and np.all(cells <= hi + ov.voxel_size_m)
    # funart check sweeps the predicted joints of mask-only parts (collision geometry from the O-Voxel)
    assert obj.parts and all(p.mesh is None for p in obj.parts)
    rc = main(["check", str(tmp_path / "out"), "--out", str(tmp_path / "check"), "--no-pictures", "--quiet", "--write-scene"])
    assert main(["check", str(tmp_path / "out" / "scene_graph.json"), "--out", str(tmp_path / "check_file"), "--no-pictures", "--quiet"]) == rc
    import json

    report = json.loads((tmp_path / "check" / "report.json").read_text())
    flagged = any(j["flags"] for o in report["objects"] for j in o["joints"])
    assert rc == (3 if flagged else 0)  # funart.exit_codes: FLAGGED, OK
    movable = [p for p in obj.parts if p.joint.type != "fixed"]
    assert len(report["objects"][0]["joints"]) == len(movable) and not report["objects"][0]["skipped"]
    # funart export builds the same geometry: every predicted body gets collision hulls in the MJCF
    assert main(["export", str(tmp_path / "out"), "--out", str(tmp_path / "export"), "--formats", "mjcf", "--no-cache"]) == 0
    mjcf = (tmp_path / "export" / "mjcf" / "scene.xml").read_text()
    assert all(f'name="cab0__{p.name}__hull0"' in mjcf for p in movable) and 'name="cab0__base__hull0"' in mjcf
    checked = load_scene(tmp_path / "check" / "scene")
    assert all(p.mesh is not None for p in checked.objects[0].parts)  # voxel meshes travel with the written-back scene
    from funart.prediction_folder import read_prediction_ovoxels

    assert len(read_prediction_ovoxels(tmp_path / "check" / "scene", checked)[obj.name]) == len(ov)  # so do its O-Voxels
    import shutil

    graph_file = tmp_path / "check" / "scene" / "scene_graph.json"
    legacy = graph_file.read_text()
    graph_file.write_text(legacy.replace('"ovoxel_frame": "object"', '"ovoxel_frame": "world"'))
    capsys.readouterr()
    assert main(["check", str(tmp_path / "check" / "scene"), "--out", str(tmp_path / "check3"), "--quiet"]) == 2
    assert 'extras.prediction.ovoxel_frame = "world", expected "object"' in capsys.readouterr().err
    graph_file.write_text(legacy)
    shutil.rmtree(tmp_path / "check" / "scene" / "ovoxels")
    capsys.readouterr()
    assert main(["check", str(tmp_path / "check" / "scene"), "--out", str(tmp_path / "check3"), "--quiet"]) == 2
    assert "ovoxels/cab0.npz: the O-Voxel of predicted object 'cab0' is missing" in capsys.readouterr().err
    assert not (tmp_path / "check3").exists()
    # a folder of scene folders -> one output folder each
    assert main(["predict", str(tmp_path / "scenes"), "--out", str(tmp_path / "out2"), *common]) == 0
    assert (tmp_path / "out2" / "cab" / "scene_graph.json").is_file()
    capsys.readouterr()


def test_predict_repair_flag(cabinet, tmp_path, capsys):
    """--repair sweeps each predicted joint's alternatives and records the decision on the part;
    --no-repair leaves the predicted joints as the predictor gave them."""
    scene_dir = tmp_path / "cab"
    save_scene(single_object_scene(cabinet, "cab_scene"), scene_dir)
    torch.manual_seed(0)
    weights = save_weights(FunArtPredictor(get_preset("tiny")), tmp_path / "tiny.safetensors")
    _write_backbone(tmp_path / "bb")
    common = [str(scene_dir), "--weights", str(weights), "--preset", "tiny", "--backbone", str(tmp_path / "bb"), "--resolution", "32",
              "--device", "cpu", "--min-score", "0", "--quiet"]
    capsys.readouterr()
    assert main(["predict", *common, "--out", str(tmp_path / "off"), "--no-repair"]) == 0
    assert "repaired" not in capsys.readouterr().out
    off = load_scene(tmp_path / "off").objects[0]
    assert off.parts and not any("repair" in p.extras for p in off.parts) and "repair" not in off.extras
    assert main(["predict", *common, "--out", str(tmp_path / "on"), "--repair"]) == 0
    assert "predicted joints repaired" in capsys.readouterr().out
    on = load_scene(tmp_path / "on").objects[0]
    judged = [p for p in on.parts if "repair" in p.extras]
    assert judged and on.extras["repair"]["judged"] == len(judged)
    assert on.extras["repair"]["repaired"] == sum(p.extras["repair"]["repaired"] for p in judged)
    for p in judged:  # a part keeps its mask; only a repaired joint differs from the unrepaired prediction
        before = off.part(p.name)
        assert p.grounding.mask.tolist() == before.grounding.mask.tolist()
        assert (p.joint == before.joint) or p.extras["repair"]["repaired"]


def test_predict_command_errors(cabinet, tmp_path, capsys):
    scene_dir = tmp_path / "cab"
    save_scene(single_object_scene(cabinet), scene_dir)
    assert main(["predict", str(scene_dir), "--out", str(tmp_path / "o"), "--weights", str(tmp_path / "none.safetensors")]) == 2
    assert "predictor weights" in capsys.readouterr().err
    weights = save_weights(FunArtPredictor(get_preset("tiny")), tmp_path / "tiny.safetensors")
    assert main(["predict", str(scene_dir), "--out", str(tmp_path / "o"), "--weights", str(weights), "--preset", "cpu"]) == 2
    assert "pass --preset tiny" in capsys.readouterr().err
    (tmp_path / "bad.safetensors").write_bytes(b"garbage")
    assert main(["predict", str(scene_dir), "--out", str(tmp_path / "o"), "--weights", str(tmp_path / "bad.safetensors"), "--preset", "tiny"]) == 2
    assert "not a readable safetensors checkpoint" in capsys.readouterr().err
    assert main(["predict", str(scene_dir), "--out", str(tmp_path / "o"), "--weights", str(weights), "--preset", "tiny",
                 "--backbone", str(tmp_path / "nowhere"), "--device", "cpu"]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_predict_command_on_a_scene_map(tmp_path, capsys):
    """capture -> instance TSDF map -> funart predict MAP (direct TSDF -> O-Voxel route)."""
    import trimesh

    from funart.capture import CaptureConfig, capture_sequence
    from funart.geometry import make_transform
    from funart.mapping import MaskSegmenter, TSDFConfig, build_map, save_map
    from funart.scene import ArticulatedObject, Room, SceneGraph

    mesh = trimesh.creation.box(extents=(0.4, 0.4, 0.45), transform=trimesh.transformations.translation_matrix((0, 0, 0.225)))
    scene = SceneGraph("one_box", [ArticulatedObject("box_a", "box", base_mesh=mesh, T_world_obj=make_transform(translation=(1.0, 1.2, 0.0)))],
                       room=Room(2.4, 2.4, 2.2))
    seq = capture_sequence(scene, CaptureConfig(frames=12, width=64, height=48, seed=3))
    tsdf, _ = build_map(seq, MaskSegmenter(), TSDFConfig(voxel_size_m=0.02))
    save_map(tsdf, tmp_path / "map")
    torch.manual_seed(0)
    weights = save_weights(FunArtPredictor(get_preset("tiny")), tmp_path / "tiny.safetensors")
    _write_backbone(tmp_path / "bb")
    assert main(["predict", str(tmp_path / "map"), "--out", str(tmp_path / "out"), "--weights", str(weights), "--preset", "tiny",
                 "--backbone", str(tmp_path / "bb"), "--resolution", "32", "--device", "cpu", "--min-score", "0"]) == 0
    pred = load_scene(tmp_path / "out")
    assert pred.objects, "no instance predicted"
    for obj in pred.objects:
        # a world-aligned object frame at the instance's footprint, origin at its lowest surface point
        np.testing.assert_allclose(obj.T_world_obj[:3, :3], np.eye(3))
        if obj.grounding is not None:
            lo, hi = np.asarray(obj.grounding.bbox_min), np.asarray(obj.grounding.bbox_max)
            assert lo[2] > -0.03 and np.all(np.abs(lo[:2] + hi[:2]) < 0.1)  # voxels above the origin, centred
    box = min(pred.objects, key=lambda o: np.linalg.norm(o.T_world_obj[:2, 3] - [1.0, 1.2]))
    np.testing.assert_allclose(box.T_world_obj[:2, 3], [1.0, 1.2], atol=0.1)
    # its stored O-Voxel is re-expressed in the object frame (cells around the origin, not at the world position)
    from funart.prediction_folder import read_prediction_ovoxels
    from funart.export.voxels import ObjectVoxels

    stored = ObjectVoxels.from_ovoxel(read_prediction_ovoxels(tmp_path / "out", pred)[box.name])
    cells, lo, hi = stored.centres, np.asarray(box.grounding.bbox_min), np.asarray(box.grounding.bbox_max)
    assert np.all(np.abs(cells[:, :2].mean(0)) < 0.1) and cells[:, 2].min() > -0.05  # near the origin, not at (1.0, 1.2)
    assert np.all(cells >= lo - stored.voxel_size_m) and np.all(cells <= hi + stored.voxel_size_m)  # where the masks say
    capsys.readouterr()


def test_predict_default_resolution():
    """128 for objects with meshes merged with the rules, 64 (the native backbone's) for maps and the decoder alone."""
    from funart.commands.predict import default_resolution

    assert default_resolution("scene", decoder_only=False) == 128 and default_resolution("folders", decoder_only=False) == 128
    assert default_resolution("map", decoder_only=False) == 64
    assert default_resolution("scene", decoder_only=True) == 64 and default_resolution("map", decoder_only=True) == 64


def test_predict_shows_one_progress_step_per_object_on_a_terminal(cabinet, tmp_path, terminal, capsys):
    from funart.scene import SceneGraph

    scene_dir = tmp_path / "two"
    save_scene(SceneGraph("two", [cabinet, generate_object("nightstand", 1, name="ns1")]), scene_dir)
    weights = save_weights(FunArtPredictor(get_preset("tiny")), tmp_path / "tiny.safetensors")
    _write_backbone(tmp_path / "bb")
    common = [str(scene_dir), "--weights", str(weights), "--preset", "tiny", "--backbone", str(tmp_path / "bb"), "--resolution", "32", "--device", "cpu"]
    assert main(["predict", *common, "--out", str(tmp_path / "quiet"), "--quiet"]) == 0
    assert terminal.text() == ""
    assert main(["predict", *common, "--out", str(tmp_path / "shown")]) == 0
    drawn = terminal.text()
    assert "predict two" in drawn and "2/2" in drawn and "ns1" in drawn  # the last state is always drawn
    capsys.readouterr()
