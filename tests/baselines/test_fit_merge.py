"""``benchmarks/fit_merge.py``: the choice of a weight, its cross-validation on hand-made scores,
the merge it scores being ``funart predict``'s, an end-to-end smoke fit, and the shipped
``MergeConfig`` defaults matching the committed fit record."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _helpers import REPO, benchmark_script, tiny_random_model

from funart.errors import ConfigError, InputError
from funart.eval import ROTATION, EvalScene, GTInstance

Z = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def fm():
    return benchmark_script("fit_merge")


def _scene(good: bool, name: str) -> EvalScene:
    """One door on 8 points; good: the true part alone (AP50 1), else a false part ranked above it (AP50 0.25)."""
    labels = np.array([1, 1, 1, 1, 0, 0, 0, 0])
    tp, fp = [1, 1, 1, 1, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0, 0, 0]  # the false part: IoU 0.25 with the door
    masks, scores = ([tp], [0.9]) if good else ([tp, fp], [0.5, 0.9])
    K = len(scores)
    return EvalScene(name=name, gt_labels=labels, gt_instances={1: GTInstance(ROTATION, np.zeros(3), Z)},
                     pred_masks=np.asarray(masks, bool), pred_scores=np.asarray(scores, float), pred_classes=np.full(K, ROTATION),
                     pred_origins=np.zeros((K, 3)), pred_axes=np.tile(Z, (K, 1)))


def _units(fm, best_of: dict[str, float], grid) -> list:
    """One unit per id, good only at the weight ``best_of[id]`` (and bad for the rules alone)."""
    return [fm.Unit(uid, "s", uid.split("_")[0], {p: [_scene(p == best, uid)] for p in [fm.RULES, *grid]})
            for uid, best in best_of.items()]


def test_choose_takes_the_best_and_breaks_ties_towards_the_smaller_weight(fm):
    assert fm.choose([0.5, 0.1, 1.0], {0.1: 1.0, 0.5: 3.0, 1.0: 2.0}.get) == 0.5
    assert fm.choose([1.0, 0.5, 0.1], lambda w: 7.0) == 0.1
    score = {0.1: 10.0, 0.2: 9.8, 0.5: 9.0, 1.0: 4.0}.get
    assert fm.choose([0.1, 0.2, 0.5, 1.0], score, tolerance=0.5, tiebreak={0.1: 50.0, 0.2: 70.0, 0.5: 90.0, 1.0: 99.0}) == 0.2
    assert fm.choose([0.1, 0.2, 0.5, 1.0], score, tolerance=0.0, tiebreak={0.1: 50.0, 0.2: 70.0, 0.5: 90.0, 1.0: 99.0}) == 0.1
    with pytest.raises(InputError, match="grid is empty"):
        fm.choose([], lambda w: 0.0)


def test_split_halves_are_seeded_disjoint_and_cover_every_unit(fm):
    units = [f"u{i}" for i in range(7)]
    a, b = fm.split_halves(units, seed=3)
    assert (len(a), len(b)) == (4, 3) and sorted(a + b) == sorted(units)
    assert fm.split_halves(units, seed=3) == (a, b) and fm.split_halves(units, seed=4) != (a, b)


def test_metrics_and_objective_on_hand_made_scenes(fm):
    m = fm.metrics([_scene(True, "a"), _scene(False, "b")])
    assert m["interactable AP50"] is None and m["translation AP50"] is None  # no interactables, no drawers
    assert 0 < m["AP50"] < 100 and m["AP50 +origin+axis"] == m["AP50"]
    assert fm.objective(m) == pytest.approx(m["AP50"])
    assert fm.objective(fm.metrics([_scene(True, "a")])) == pytest.approx(100.0)


def test_metrics_are_the_evaluators_numbers(fm):
    from funart.eval import TRANSLATION, evaluate

    gts = {1: GTInstance(ROTATION, np.zeros(3), Z), 2: GTInstance(TRANSLATION, np.zeros(3), Z)}
    labels = np.array([1, 1, 1, 1, 2, 2, 2, 0])
    masks = np.array([[1, 1, 1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 1, 1, 0, 0], [0, 0, 0, 0, 1, 1, 1, 1]], bool)
    s = EvalScene(name="x", gt_labels=labels, gt_instances=gts, pred_masks=masks, pred_scores=np.array([0.4, 0.9, 0.6]),
                  pred_classes=np.array([ROTATION, TRANSLATION, TRANSLATION]), pred_origins=np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0.0]]),
                  pred_axes=np.array([Z, Z, [1, 0, 0]]), gt_interact=np.array([0, 0, 1, 1, 0, 2, 2, 0]),
                  pred_interact_masks=np.array([[0, 0, 1, 1, 0, 0, 0, 0], [0, 0, 0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 0, 1, 1, 0]], bool))
    r, m = evaluate([s, _scene(False, "y")]), fm.metrics([s, _scene(False, "y")])
    assert m["AP50"] == pytest.approx(100 * r.segmentation["mean"]["AP50"], abs=0.01)
    assert m["AP50 +origin+axis"] == pytest.approx(100 * r.articulation["AP50 +origin+axis (standard)"]["mean"], abs=0.01)
    assert m["translation AP50"] == pytest.approx(100 * r.segmentation["translation"]["AP50"], abs=0.01)
    assert fm.metrics([s])["interactable AP50"] == pytest.approx(100 * evaluate([s]).interactable["mean"]["AP50"], abs=0.01)
    assert 0 < m["AP50"] < 100 and m["interactable AP50"] is None  # one scene without interactables: none for the set


def test_cross_validation_picks_the_weight_the_fit_units_prefer(fm):
    grid = [0.1, 0.5, 1.0]
    units = _units(fm, {"door_1": 0.5, "door_2": 0.5, "lamp_1": 0.5, "lamp_2": 0.5}, grid)
    cv = fm.cross_validate(units, grid, seed=0)
    assert [h["chosen"] for h in cv["split_half"]["halves"]] == [0.5, 0.5]
    for h in cv["split_half"]["halves"]:
        assert h["held_out"]["chosen"]["AP50"] == 100.0 and h["held_out"]["rules"]["AP50"] < 100.0
        assert set(h["fit_units"]).isdisjoint(h["held_out_units"])
    logo = cv["leave_one_group_out"]
    assert [f["group"] for f in logo["folds"]] == ["door", "lamp"] and logo["held_out_pooled"]["AP50"] == 100.0


def test_cross_validation_shows_a_weight_that_does_not_carry_over(fm):
    """The lamps prefer 0.1, the doors 1.0: left out, each group is scored at the other's weight."""
    grid = [0.1, 1.0]
    units = _units(fm, {"door_1": 1.0, "door_2": 1.0, "door_3": 1.0, "lamp_1": 0.1, "lamp_2": 0.1}, grid)
    entry = fm.fit_setting(units, grid, seed=0, current=1.0)
    assert entry["chosen"] == 1.0 and entry["grid"]["1.0"]["objective"] > entry["grid"]["0.1"]["objective"]
    logo = entry["cross_validation"]["leave_one_group_out"]
    assert {f["group"]: f["chosen"] for f in logo["folds"]} == {"door": 0.1, "lamp": 1.0}
    assert logo["held_out_pooled"]["AP50"] < entry["grid"]["1.0"]["all"]["AP50"]  # in-sample overrates it
    assert not entry["rules_alone_beats_chosen"]


def test_the_fit_scores_the_merge_funart_predict_makes(fm, tmp_path):
    """PairMethod at a weight = DecoderMethod merged at that weight, part for part."""
    pytest.importorskip("funart.backbone")
    from funart.model.ensemble import MergeConfig
    from funart.model.inference import InferenceConfig
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel
    from funart.pipeline.methods import DecoderMethod
    from funart.procgen import generate_object

    bb, weights = tiny_random_model(tmp_path / "w")
    obj = generate_object("base_cabinet", seed=1)
    ov = mesh_to_ovoxel(obj.mesh_at(), config=MeshToOVoxelConfig(resolution=32))
    inference = InferenceConfig(min_score=0.0)
    dec = DecoderMethod.load(weights, str(bb), "tiny", "cpu", decoder_only=True, inference=inference)
    pair = fm.PairMethod(dec, "decoder_weight_mesh")
    for w in (0.1, 1.0):
        merged = DecoderMethod.load(weights, str(bb), "tiny", "cpu", merge=MergeConfig(decoder_weight_mesh=w), inference=inference,
                                    extractor=dec.extractor).predict(ov, "o", "base_cabinet", surface="mesh")
        pair.point = w
        got = pair.predict(ov, "o", "base_cabinet", surface="mesh")
        assert [(p.name, p.extras["source"], p.scores.predictor) for p in got.parts] == \
               [(p.name, p.extras["source"], p.scores.predictor) for p in merged.parts]
        assert all(np.array_equal(a.grounding.mask, b.grounding.mask) for a, b in zip(got.parts, merged.parts))
    pair.point = fm.RULES
    assert all(p.extras.get("source") is None for p in pair.predict(ov, "o", "base_cabinet", surface="mesh").parts)
    assert len(pair.pairs) == 1  # predicted once for every point


def test_smoke_fit_writes_a_record_with_provenance(fm, tmp_path, capsys):
    pytest.importorskip("funart.backbone")
    from funart.model.ensemble import MergeConfig

    bb, weights = tiny_random_model(tmp_path / "w")
    out = tmp_path / "fit.json"
    rc = fm.main(["--splits", "funart-synth-val", "--tiebreak-splits", "funart-synth-test", "--tolerance", "100", "--smoke",
                  "--settings", "gt-objects", "--limit", "2", "--grid", "0.1,1",
                  "--resolution", "32", "--weights", str(weights), "--backbone", str(bb), "--preset", "tiny", "--cache", str(tmp_path / "c"),
                  "--out", str(out), "--quiet"])
    assert rc == 0
    rec = json.loads(out.read_text())
    assert rec["schema"] == "funart.merge_fit" and rec["meta"]["git_commit"] and "--grid 0.1,1" in rec["meta"]["command"]
    assert rec["meta"]["splits"][0]["name"] == "funart-synth-val" and rec["meta"]["inference"]["min_score"] == 0.0
    entry = rec["settings"]["gt-objects"]
    assert entry["field"] == "decoder_weight_mesh" and entry["resolution"] == 32
    default = MergeConfig().decoder_weight_mesh  # today's default is always scored
    assert set(entry["grid"]) == {"rules", "0.1", "1.0", str(default)} and rec["chosen"]["decoder_weight_mesh"] in (0.1, 1.0, default)
    tb = {float(w): row["objective"] for w, row in entry["tiebreak"]["grid"].items() if w != "rules"}
    assert rec["chosen"]["decoder_weight_mesh"] == fm.choose(sorted(tb), tb.get)  # tolerance 100: every weight tied
    assert rec["meta"]["tiebreak_splits"][0]["name"] == "funart-synth-test" and entry["tolerance"] == 100.0
    assert len(entry["units"]) == 2 and len(entry["cross_validation"]["split_half"]["halves"]) == 2
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["chosen"] == rec["chosen"]


def test_bad_options_are_one_clear_line(fm, tmp_path):
    base = ["--cache", str(tmp_path), "--out", str(tmp_path / "f.json")]
    with pytest.raises(ConfigError, match="decoder_weight_mesh: expected a number in \\(0, 1\\], got 0"):
        fm.main([*base, "--grid", "0,0.5"])
    with pytest.raises(InputError, match="--grid 'a': expected comma-separated numbers"):
        fm.main([*base, "--grid", "a"])
    with pytest.raises(InputError, match="--tolerance -1.0: expected a number >= 0"):
        fm.main([*base, "--tolerance", "-1"])
    with pytest.raises(InputError, match="--settings 'scans'"):
        fm.main([*base, "--settings", "scans"])
def test_shipped_merge_defaults_are_the_committed_fit(fm):
    """A refit that is not copied into MergeConfig (or a default changed by hand) fails here."""
    from funart.model.ensemble import MergeConfig

    record = json.loads((REPO / "benchmarks" / "merge_fit.json").read_text())
    assert record["schema"] == "funart.merge_fit" and record["meta"]["git_commit"]
    for field, value in record["chosen"].items():
        assert getattr(MergeConfig(), field) == pytest.approx(value), field
