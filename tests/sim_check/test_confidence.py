"""The simulation-confidence formula, the fusion rule, the logistic fit and the AUC."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from funart.errors import ConfigError, SimCheckError
from funart.sim_check.confidence import (
    FUSION_FILE,
    ConfidenceConfig,
    FusionModel,
    fit_logistic,
    load_fusion,
    logit,
    roc_auc,
    roc_auc_interval,
    sigmoid,
    simulation_confidence,
)


def test_perfect_sweep_scores_one_and_bounds():
    assert simulation_confidence(1.0, 0.0, math.inf) == 1.0
    assert simulation_confidence(1.0, 0.001, math.inf) == 1.0  # within the tolerance
    worst = simulation_confidence(0.0, 1.0, 0.0, ["detached", "wrong_direction", "axis_far_from_part"])
    assert 0.0 <= worst < 0.01


def test_monotone_in_every_input():
    fs = np.linspace(0, 1, 6)
    ps = [0.0, 0.002, 0.005, 0.02, 0.1]
    cs = [0.0, 0.001, 0.005, 0.02, math.inf]
    flag_sets = [(), ("collides_in_range",), ("wrong_range",), ("wrong_range", "detached")]
    grid = {(f, p, c, k): simulation_confidence(f, p, c, flag_sets[k]) for f, p, c, k in itertools.product(fs, ps, cs, range(4))}
    for (f, p, c, k), v in grid.items():
        assert 0.0 <= v <= 1.0
        i, j, l = list(fs).index(f), ps.index(p), cs.index(c)
        if i + 1 < len(fs):
            assert grid[(fs[i + 1], p, c, k)] >= v  # more free range: not lower
        if j + 1 < len(ps):
            assert grid[(f, ps[j + 1], c, k)] <= v  # deeper penetration: not higher
        if l + 1 < len(cs):
            assert grid[(f, p, cs[l + 1], k)] >= v  # more clearance: not lower
        if k + 1 < 4:
            assert grid[(f, p, c, k + 1)] <= v  # an added flag: not higher
    # strictly: blocked next to rest is far below a free sweep
    assert simulation_confidence(0.0, 0.05, math.inf) < 0.2 < 0.9 < simulation_confidence(1.0, 0.0, 0.01)


def test_formula_values():
    cfg = ConfidenceConfig()
    # f = 0.5, p = 12 mm (10 mm beyond tol), c = 2 mm, flag wrong_range (0.7)
    expected = (0.2 + 0.8 * 0.5) * (1 - 0.5 * (1 - math.exp(-1.0))) * (1 - 0.1 * math.exp(-1.0)) * 0.7
    assert simulation_confidence(0.5, 0.012, 0.002, ["wrong_range"], 0.002, cfg) == pytest.approx(expected)


def test_confidence_rejects_nan():
    with pytest.raises(SimCheckError, match="free_fraction must be finite"):
        simulation_confidence(float("nan"), 0.0, 1.0)
    with pytest.raises(SimCheckError, match="min_clearance_m is NaN"):
        simulation_confidence(1.0, 0.0, float("nan"))
    with pytest.raises(ConfigError, match="flag_weights"):
        ConfidenceConfig(flag_weights={"detached": 2.0})


def test_default_fusion_is_product_of_odds():
    m = FusionModel()
    for p, s in [(0.8, 0.9), (0.3, 0.6), (0.5, 0.5), (0.99, 0.01)]:
        odds = p / (1 - p) * s / (1 - s)
        assert m.fuse(p, s) == pytest.approx(odds / (1 + odds))
    assert m.fuse(None, 0.7) == pytest.approx(0.7)  # a missing predictor counts as 0.5
    assert m.fuse(0.7, None) == 0.7 and m.fuse(None, None) is None


def test_fusion_rule_with_fitted_coefficients():
    m = FusionModel(a=1.0, b=2.0, prior_logit=math.log(0.25))
    p, s = 0.6, 0.8
    llr = 1.0 + 2.0 * logit(s) - math.log(0.25)
    assert m.sim_llr(s) == pytest.approx(llr)
    assert m.fuse(p, s) == pytest.approx(sigmoid(logit(p) + llr))
    assert m.sim_probability(s) == pytest.approx(sigmoid(1.0 + 2.0 * logit(s)))
    # monotone in both scores
    assert m.fuse(0.7, s) > m.fuse(0.6, s) and m.fuse(p, 0.9) > m.fuse(p, 0.8)
    m2 = FusionModel(kind="logistic2", w=(0.5, 1.5, 0.7))
    assert m2.fuse(p, s) == pytest.approx(sigmoid(0.5 + 1.5 * logit(p) + 0.7 * logit(s)))
    with pytest.raises(SimCheckError, match="predictor score must be in"):
        m.fuse(1.5, 0.5)


def test_fusion_json_roundtrip(tmp_path):
    m = FusionModel(a=0.3, b=1.7, prior_logit=-1.2, info={"n": 10})
    m.save(tmp_path / "f.json")
    assert load_fusion(tmp_path / "f.json") == m
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_fusion(tmp_path / "bad.json")
    with pytest.raises(ConfigError, match=r"missing.json: missing \(fusion coefficients\)"):
        load_fusion(tmp_path / "missing.json")


def test_shipped_fusion_file_loads():
    """The shipped fusion: fitted on the shipped predictor's labelled predictions, both scores
    raise the fused one, and together they rank true positives better than either alone."""
    m = load_fusion()
    if FUSION_FILE.is_file():
        data = json.loads(FUSION_FILE.read_text())
        assert m.kind == data["kind"] == "logistic2" and list(m.w) == data["w"]
        assert m.w[1] > 0 and m.w[2] > 0  # higher predictor score / sim confidence -> more likely correct
        assert m.info["cases"] == "predictions" and m.info["auc_fused"] > max(m.info["auc_predictor"], m.info["auc_sim"])
        assert m.fuse(0.6, 0.9) > m.fuse(0.6, 0.2) and m.fuse(0.8, 0.5) > m.fuse(0.3, 0.5)


def test_fit_logistic_recovers_coefficients():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4000, 1))
    y = (rng.random(4000) < sigmoid(-0.5 + 2.0 * x[:, 0])).astype(float)
    w = fit_logistic(x, y, l2=0.0)
    assert w[0] == pytest.approx(-0.5, abs=0.15) and w[1] == pytest.approx(2.0, abs=0.2)
    with pytest.raises(SimCheckError, match="all one class"):
        fit_logistic(x, np.ones(4000))


def test_roc_auc_matches_pairwise_count():
    rng = np.random.default_rng(1)
    s = np.round(rng.random(60), 1)  # ties on purpose
    y = rng.random(60) < 0.4
    pos, neg = s[y], s[~y]
    brute = np.mean([(a > b) + 0.5 * (a == b) for a in pos for b in neg])
    assert roc_auc(s, y) == pytest.approx(brute)
    assert roc_auc([0.9, 0.8, 0.1], [1, 1, 0]) == 1.0 and roc_auc([0.1, 0.9], [1, 0]) == 0.0
    with pytest.raises(SimCheckError, match="both classes"):
        roc_auc([0.1, 0.2], [1, 1])


def test_the_auc_interval_widens_with_fewer_positives():
    rng = np.random.default_rng(2)
    neg = rng.normal(0.0, 1.0, 200)
    few, many = rng.normal(1.0, 1.0, 8), rng.normal(1.0, 1.0, 200)
    lo8, hi8 = roc_auc_interval(np.r_[few, neg], np.r_[np.ones(8), np.zeros(200)], n_boot=500)
    lo200, hi200 = roc_auc_interval(np.r_[many, neg], np.r_[np.ones(200), np.zeros(200)], n_boot=500)
    assert lo8 < roc_auc(np.r_[few, neg], np.r_[np.ones(8), np.zeros(200)]) < hi8
    assert hi8 - lo8 > 2 * (hi200 - lo200) and 0.6 < lo200 < 0.76 < hi200 < 0.82  # AUC of N(1, 1) vs N(0, 1) is 0.76
    assert roc_auc_interval([0.9, 0.1], [1, 0], n_boot=10) == (1.0, 1.0)
    assert roc_auc_interval(np.r_[few, neg], np.r_[np.ones(8), np.zeros(200)], n_boot=500) == (lo8, hi8)  # seeded
    with pytest.raises(SimCheckError, match="level"):
        roc_auc_interval([0.9, 0.1], [1, 0], level=1.5)


def test_the_confidence_is_the_same_number_in_every_process():
    """Flag weights multiply in a fixed order: a set of strings iterates by hash, which Python
    seeds per process, so an unordered product differed in the last bit between two workers."""
    import os
    import subprocess
    import sys

    from funart.sim_check import confidence

    code = ("import importlib.util, sys; spec = importlib.util.spec_from_file_location('conf', sys.argv[1]); "
            "m = sys.modules['conf'] = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); "
            "print(repr(m.simulation_confidence(0.83, 0.011, 0.0, "
            "['detached', 'rest_outside_range', 'leaves_parent', 'wrong_range', 'against_prior', 'penetrating_at_rest'])))")
    outs = {subprocess.run([sys.executable, "-c", code, confidence.__file__], capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": str(seed)}).stdout for seed in range(12)}
    assert len(outs) == 1, outs


def test_framing_term_scales_an_unframed_front_and_is_checked():
    cfg = ConfidenceConfig()
    assert simulation_confidence(1.0, 0.0, math.inf, framed=0.0) == pytest.approx(cfg.frame_floor)
    assert simulation_confidence(1.0, 0.0, math.inf, framed=cfg.frame_full) == simulation_confidence(1.0, 0.0, math.inf, framed=1.0) == 1.0
    assert simulation_confidence(1.0, 0.0, math.inf, framed=0.5 * cfg.frame_full) < 1.0
    with pytest.raises(SimCheckError, match="framed"):
        simulation_confidence(1.0, 0.0, math.inf, framed=1.5)
    with pytest.raises(ConfigError, match="frame_full"):
        ConfidenceConfig(frame_full=0.0)
