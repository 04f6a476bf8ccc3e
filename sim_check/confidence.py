"""Simulation confidence of a joint and its fusion with the predictor's score.

Simulation confidence (in [0, 1]; monotone: non-decreasing in the free fraction and the
clearance, non-increasing in the penetration and in every added flag)::

    conf = (eps + (1 - eps) * f) * P(p) * C(c) * prod_{flag} w_flag
    P(p) = 1 - beta * (1 - exp(-max(p - tol, 0) / p0))       penetration term
    C(c) = 1 - gamma * exp(-max(c, 0) / c0)                   clearance term

f: collision-free fraction of the swept range (largest free interval containing rest / range
length), p: largest excess penetration over the range (m), tol: the sweep's penetration
tolerance, c: smallest clearance over the free interval of pairs not adjacent at rest (m,
inf when nothing came within the probe). Defaults: eps = 0.2, beta = 0.5, p0 = 0.01 m,
gamma = 0.1, c0 = 0.002 m, flag weights in ``ConfidenceConfig.flag_weights``. A joint whose
farthest point travels less than ``CheckConfig.min_travel_m`` (1 cm: a button) is below the
hulls' resolution; the runner gives it the neutral 0.5 instead (flag ``small_motion``). On
cells of a scanned object, the share u of the free motion that passes through space the capture
never observed (``cells.unobserved_grid``) is no evidence either way: conf <- (1 - u) conf + u 0.5.
On cells of a predicted part of a complete surface (no unobserved grid: GT objects), before
that, the framing term F(r) = phi + (1 - phi) * min(r / r_full, 1) multiplies conf, r the share
of the part's front outline with other material beside it in its plane
(``cells.CellObject.framed_fraction``): a front set into an opening of its parent is framed; a
mask whose outline is the object's silhouette may as well be a fixed face (a top panel welded
to its sides sweeps as freely as a lid). Defaults phi = ``frame_floor``, r_full =
``frame_full`` (``ConfidenceConfig``).

Fusion (``FusionModel``): independent evidence in log-odds. A logistic regression fitted on
the procedural library (ground-truth joints = correct, corrupted joints = wrong,
``funart.sim_check.calibration``) calibrates the simulation confidence,
``P(correct | sim) = sigmoid(a + b * logit(sim))`` at the calibration set's prior
``prior_logit = log(n_correct / n_wrong)``, so the simulation's log likelihood ratio is
``llr(sim) = a + b * logit(sim) - prior_logit`` and::

    fused = sigmoid(logit(predictor) + llr(sim))      (predictor missing: predictor = 0.5)

With a calibration set of real predictions (``calibration.prediction_cases``: a predictor's
joints labelled true / false positive by the protocol), kind "logistic2" fits
``fused = sigmoid(w0 + w1 * logit(predictor) + w2 * logit(sim))`` directly; the shipped
``sim_check/fusion.json`` is such a fit for the shipped predictor
(``funart train fusion --predictions``; without ``--predictions`` it refits the
naive-Bayes form above on GT vs corrupted joints).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np

from funart.errors import ConfigError, SimCheckError, shown
from funart.fsio import atomic_write_text, read_json

FUSION_FILE = Path(__file__).with_name("fusion.json")
_EPS_PROB = 1e-4

DEFAULT_FLAG_WEIGHTS: dict[str, float] = {
    "detached": 0.3,
    "rest_outside_range": 0.3,
    "leaves_parent": 0.4,
    "blocked_near_rest": 1.0,  # already priced in by the free fraction
    "wrong_direction": 0.5,
    "wrong_range": 0.7,
    "blocked_both_directions": 0.5,
    "collides_in_range": 1.0,  # already priced in by the free fraction
    "axis_far_from_part": 0.4,
    "opens_into_parent": 0.4,
    "detaches_in_range": 0.4,
    "kind_label_mismatch": 0.5,
    "penetrating_at_rest": 0.8,
    "axis_mismatch": 0.5,
    "against_prior": 0.3,
    "does_not_clear_opening": 0.4,
    "axis_off_centre": 0.4,
}


FRAME_FLOOR = 0.9
FRAME_FULL = 0.4


@dataclass(frozen=True)
class ConfidenceConfig:
    """Constants of the simulation-confidence formula (module docstring)."""

    eps: float = 0.2
    beta: float = 0.5
    p0_m: float = 0.01
    gamma: float = 0.1
    c0_m: float = 0.002
    flag_weights: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_FLAG_WEIGHTS))
    frame_floor: float = FRAME_FLOOR
    """framing term of an unframed front (module docstring; 1: framing ignored)"""
    frame_full: float = FRAME_FULL
    """framed share of the outline at which the framing term is 1"""

    def __post_init__(self) -> None:
        if not (isinstance(self.frame_full, (int, float)) and 0.0 < self.frame_full <= 1.0):
            raise ConfigError(f"ConfidenceConfig.frame_full: expected a share in (0, 1], got {shown(self.frame_full)}")
        for name in ("eps", "beta", "gamma", "frame_floor"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ConfigError(f"ConfidenceConfig.{name}: expected a number in [0, 1], got {shown(v)}")
        for name in ("p0_m", "c0_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"ConfidenceConfig.{name}: expected a positive length in m, got {shown(v)}")
        for k, w in self.flag_weights.items():
            if not (isinstance(w, (int, float)) and 0.0 <= w <= 1.0):
                raise ConfigError(f"ConfidenceConfig.flag_weights[{k!r}]: expected a weight in [0, 1], got {w!r}")


def simulation_confidence(
    free_fraction: float,
    max_penetration_m: float,
    min_clearance_m: float,
    flags: Iterable[str] = (),
    penetration_tol_m: float = 0.002,
    config: ConfidenceConfig = ConfidenceConfig(),
    framed: float | None = None,
) -> float:
    """The documented simulation confidence in [0, 1] (module docstring); ``framed``: the
    framed share of a cell part's front outline (None: no framing term)."""
    values = {"free_fraction": free_fraction, "max_penetration_m": max_penetration_m}
    for name, v in values.items():
        if v is None or not math.isfinite(float(v)):
            raise SimCheckError(f"simulation_confidence: {name} must be finite, got {shown(v)}")
    f = float(np.clip(free_fraction, 0.0, 1.0))
    p = max(float(max_penetration_m) - penetration_tol_m, 0.0)
    c = float(min_clearance_m) if min_clearance_m is not None else math.inf
    if math.isnan(c):
        raise SimCheckError("simulation_confidence: min_clearance_m is NaN")
    conf = (config.eps + (1.0 - config.eps) * f)
    conf *= 1.0 - config.beta * (1.0 - math.exp(-p / config.p0_m))
    conf *= 1.0 - config.gamma * math.exp(-max(c, 0.0) / config.c0_m)
    if framed is not None:
        if not 0.0 <= framed <= 1.0:
            raise SimCheckError(f"simulation_confidence: framed must be a share in [0, 1], got {shown(framed)}")
        conf *= config.frame_floor + (1.0 - config.frame_floor) * min(framed / config.frame_full, 1.0)
    for flag in sorted(set(flags)):  # a fixed order: a set of strings iterates by hash, which changes per process
        conf *= float(config.flag_weights.get(flag, 1.0))
    return float(np.clip(conf, 0.0, 1.0))


def logit(p: float | np.ndarray) -> float | np.ndarray:
    """log(p / (1 - p)) with p clipped to [1e-4, 1 - 1e-4]."""
    p = np.clip(np.asarray(p, dtype=np.float64), _EPS_PROB, 1.0 - _EPS_PROB)
    out = np.log(p) - np.log1p(-p)
    return float(out) if out.ndim == 0 else out


def sigmoid(x: float | np.ndarray) -> float | np.ndarray:
    out = 1.0 / (1.0 + np.exp(-np.asarray(x, dtype=np.float64)))
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class FusionModel:
    """Coefficients of the fusion rule (module docstring); ``info`` records how they were fitted."""

    kind: Literal["naive_bayes_logistic", "logistic2"] = "naive_bayes_logistic"
    a: float = 0.0
    b: float = 1.0
    prior_logit: float = 0.0
    w: tuple[float, float, float] = (0.0, 1.0, 1.0)
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in ("naive_bayes_logistic", "logistic2"):
            raise ConfigError(f"FusionModel.kind: {self.kind!r}, expected 'naive_bayes_logistic' or 'logistic2'")
        for name in ("a", "b", "prior_logit"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"FusionModel.{name}: expected a finite number, got {shown(v)}")
        if len(self.w) != 3 or not all(math.isfinite(float(x)) for x in self.w):
            raise ConfigError(f"FusionModel.w: expected 3 finite numbers, got {self.w!r}")

    def sim_probability(self, sim: float) -> float:
        """Calibrated P(correct | simulation confidence) at the calibration prior."""
        return sigmoid(self.a + self.b * logit(sim))

    def sim_llr(self, sim: float) -> float:
        """Log likelihood ratio of correct vs wrong given the simulation confidence."""
        return float(self.a + self.b * logit(sim) - self.prior_logit)

    def fuse(self, predictor: float | None, sim: float | None) -> float | None:
        """Fused score in [0, 1]; a missing predictor counts as 0.5, a missing sim gives the predictor."""
        for name, v in (("predictor", predictor), ("sim", sim)):
            if v is not None and (not math.isfinite(float(v)) or not 0.0 <= float(v) <= 1.0):
                raise SimCheckError(f"fuse: {name} score must be in [0, 1], got {shown(v)}")
        if sim is None:
            return None if predictor is None else float(predictor)
        lp = 0.0 if predictor is None else logit(predictor)
        if self.kind == "logistic2":
            w0, w1, w2 = self.w
            return float(sigmoid(w0 + w1 * lp + w2 * logit(sim)))
        return float(sigmoid(lp + self.sim_llr(sim)))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["w"] = list(self.w)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "fusion") -> "FusionModel":
        if not isinstance(d, Mapping):
            raise ConfigError(f"{where}: expected a JSON object of fusion coefficients, got {type(d).__name__}")
        unknown = sorted(set(d) - {f.name for f in fields(cls)})
        if unknown:  # a misspelt coefficient would silently fall back to its default
            raise ConfigError(f"{where}: unknown fusion keys {', '.join(unknown)}; expected some of {', '.join(f.name for f in fields(cls))}")
        try:
            return cls(
                kind=d.get("kind", "naive_bayes_logistic"),
                a=float(d.get("a", 0.0)),
                b=float(d.get("b", 1.0)),
                prior_logit=float(d.get("prior_logit", 0.0)),
                w=tuple(float(x) for x in d.get("w", (0.0, 1.0, 1.0))),
                info=dict(d.get("info", {})),
            )
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: malformed fusion coefficients: {exc}") from exc

    def save(self, path: str | Path = FUSION_FILE) -> None:
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, sort_keys=True) + "\n")


def load_fusion(path: str | Path | None = None) -> FusionModel:
    """The fusion coefficients in ``path`` (default: the shipped sim_check/fusion.json)."""
    path = Path(path) if path is not None else FUSION_FILE
    if path == FUSION_FILE and not path.is_file():
        return FusionModel(info={"note": "default product-of-odds rule: fusion.json missing"})
    return FusionModel.from_dict(read_json(path, "fusion coefficients", ConfigError), str(path))


def fit_logistic(X: np.ndarray, y: np.ndarray, l2: float = 1e-3, iters: int = 100) -> np.ndarray:
    """Logistic regression by Newton's method (IRLS) with a small L2 penalty (not on the bias).

    X: (N, D) float features (a bias column is added first); y: (N,) {0, 1}. Returns (D + 1,)
    weights [bias, w_1..w_D].
    """
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if X.ndim != 2 or len(X) != len(y) or len(y) == 0:
        raise SimCheckError(f"fit_logistic: need (N, D) features and (N,) labels, got {X.shape} and {y.shape}")
    if y.min() == y.max():
        raise SimCheckError("fit_logistic: labels are all one class; need both correct and wrong examples")
    A = np.hstack([np.ones((len(X), 1)), X])
    w = np.zeros(A.shape[1])
    reg = np.full(A.shape[1], l2)
    reg[0] = 0.0
    for _ in range(iters):
        p = sigmoid(A @ w)
        g = A.T @ (p - y) + reg * w
        H = (A * (p * (1 - p))[:, None]).T @ A + np.diag(reg) + 1e-9 * np.eye(A.shape[1])
        delta = np.linalg.solve(H, g)
        w -= delta
        if np.max(np.abs(delta)) < 1e-10:
            break
    return w


def roc_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """ROC AUC by the rank (Mann-Whitney U) formula with average ranks for ties.

    scores: (N,) float, higher = more likely positive; labels: (N,) {0, 1}.
    """
    from scipy.stats import rankdata

    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(labels).astype(bool)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        raise SimCheckError(f"roc_auc: need both classes, got {n_pos} positives and {n_neg} negatives")
    r = rankdata(s)
    return float((r[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def roc_auc_interval(scores: np.ndarray, labels: np.ndarray, level: float = 0.95, n_boot: int = 2000,
                     seed: int = 0) -> tuple[float, float]:
    """A percentile bootstrap interval of ``roc_auc`` at ``level``: positives and negatives
    resampled separately (their counts kept), ``n_boot`` draws from numpy's default_rng(seed).
    With few positives (a scanned split's 7-16 true positives) it says how far one joint moves
    the AUC."""
    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(labels).astype(bool)
    if not 0.0 < level < 1.0 or n_boot < 1:
        raise SimCheckError(f"roc_auc_interval: expected level in (0, 1) and n_boot >= 1, got {shown(level)}, {shown(n_boot)}")
    roc_auc(s, y)  # both classes present
    pos, neg = s[y], s[~y]
    rng = np.random.default_rng(seed)
    draws = [roc_auc(np.concatenate([pos[rng.integers(0, len(pos), len(pos))], neg[rng.integers(0, len(neg), len(neg))]]),
                     np.r_[np.ones(len(pos)), np.zeros(len(neg))]) for _ in range(n_boot)]
    lo, hi = np.quantile(draws, [(1.0 - level) / 2, (1.0 + level) / 2])
    return float(lo), float(hi)
