"""Fit the merge's few global weights (``funart.model.ensemble.MergeConfig``) on real shapes.

    .venv/bin/python benchmarks/fit_merge.py --cache CACHE --out FIT.json

What: the decoder alone and the rules alone predict every object of the fit splits once (default
pm-val and pm-extra-val, the held-out PartNet-Mobility objects a user would tune on), in both
settings: GT objects (mesh surfaces, R = 128) and scanned rooms (fused surfaces, R = 64), through
``benchmarks/accuracy.py``'s own loops. Then every candidate weight on a small grid merges those
two predictions (``merge_predictions``, as ``funart predict`` does) and is scored by the protocol.
One parameter per setting is fitted: the decoder's weight against the rules' (``decoder_weight_mesh``
on GT objects, ``decoder_weight_fused`` on scans, ``geometric_weight_fused`` and ``iou_threshold``
kept); the rules alone are scored beside them as the reference.

Objective (per setting, pooled over the fit splits' objects / rooms as one set): the mean of AP50
and AP50 +origin+axis (standard). Weights within ``--tolerance`` points of the best are tied; the
``--tiebreak-splits`` (e.g. FunArt-Synth val: real shapes first, procedural second) pick among the
tied ones, and remaining ties go to the smaller decoder weight (the rules rank first). Today's
default is always on the grid, so the record holds the "before" numbers too.

Why cross-validation: the fit units are few (25 GT objects, 12 rooms), so the record says what a
weight chosen without an object scores on it: split-half (units shuffled by ``--seed``, fitted on
one half, scored on the other, both ways) and leave-one-group-out (group = category for GT objects,
room for scans; the held-out predictions of every fold pooled and scored once). Never per object:
each fold picks one weight for all its objects.

Output (``--out``, written atomically): a JSON record with the command, commit, date, machine, the
splits' fingerprints, the predictor's weights and inference config, the objective, every grid
point's metrics (all units and per split), the cross-validation and the chosen weights. The
shipped ``MergeConfig`` defaults name the record they came from (``benchmarks/merge_fit.json``).
Predictions are computed once per run (decoder features, captures and maps cached under
``--cache``); on the shared 2-core VM (load 7-9, warm caches) pm-val + pm-extra-val take about
7 min, 13 min with the FunArt-Synth val tie-break. The shipped record's command:

    .venv/bin/python benchmarks/fit_merge.py --splits pm-val,pm-extra-val \
        --tiebreak-splits funart-synth-val --tolerance 1 --cache CACHE --out benchmarks/merge_fit.json
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import logging
import math
import os
import platform
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from funart.cli_options import add_predictor_options  # noqa: E402
from funart.errors import InputError  # noqa: E402
from funart.fsio import atomic_write_text  # noqa: E402
from funart.model.ensemble import MergeConfig, merge_predictions  # noqa: E402
from funart.provenance import git_dirty, git_sha  # noqa: E402

log = logging.getLogger("fit_merge")

SETTINGS = {"gt-objects": ("decoder_weight_mesh", 128), "reconstructed": ("decoder_weight_fused", 64)}
"""setting -> (the MergeConfig field fitted there, its resolution)"""
DEFAULT_GRID = (0.02, 0.05, 0.1, 0.2, 0.33, 0.5, 0.67, 1.0)
RULES = "rules"
"""the grid's reference point: the rules alone (not a MergeConfig)"""
OBJECTIVE = "mean of AP50 and AP50 +origin+axis (standard), movable parts, pooled over the fit splits' units"


# ------------------------------------------------------------------------------------------------
# metrics and the choice of a weight (pure: tested on hand-made scores)
# ------------------------------------------------------------------------------------------------
def metrics(scenes: Sequence) -> dict:
    """The four numbers the issue reports, in percent, on one set of ``EvalScene``: the values of
    ``funart.eval.evaluate``'s tables, computed at IoU 0.5 only (the fit scores thousands of subsets)."""
    from funart.eval.data import TRANSLATION
    from funart.eval.metrics import _ap_over

    def mean(per_class: dict) -> float | None:
        vals = [v for v in per_class.values() if not math.isnan(v)]
        return round(100 * float(np.mean(vals)), 2) if vals else None

    def one(v: float) -> float | None:
        return None if math.isnan(v) else round(100 * float(v), 2)

    base = _ap_over(scenes, 0.5)
    has_interact = bool(scenes) and all(s.gt_interact is not None and s.pred_interact_masks is not None for s in scenes)
    return {"AP50": mean(base), "AP50 +origin+axis": mean(_ap_over(scenes, 0.5, criterion="+origin+axis (standard)")),
            "interactable AP50": mean(_ap_over(scenes, 0.5, which="interact")) if has_interact else None,
            "translation AP50": one(base[TRANSLATION])}


def objective(m: dict) -> float:
    """The fitted number: mean of AP50 and AP50 +origin+axis (a missing value counts 0)."""
    return 0.5 * ((m["AP50"] or 0.0) + (m["AP50 +origin+axis"] or 0.0))


def choose(grid: Sequence[float], score: Callable[[float], float], tolerance: float = 0.0,
           tiebreak: dict[float, float] | None = None) -> float:
    """The grid weight with the highest ``score`` (real shapes). Weights within ``tolerance``
    points of the best are tied; ``tiebreak`` (weight -> objective on a second set, e.g. the
    procedural val split) picks among them; remaining ties go to the smaller weight."""
    if not grid:
        raise InputError("fit_merge: the weight grid is empty")
    best = max(score(w) for w in grid)
    tied = [w for w in sorted(grid) if score(w) >= best - tolerance - 1e-9]
    return max(tied, key=lambda w: ((tiebreak or {}).get(w, 0.0), score(w), -w))


def split_halves(units: Sequence[str], seed: int) -> tuple[list[str], list[str]]:
    """Two halves of ``units`` after a seeded shuffle (the first one gets the odd unit)."""
    order = [units[i] for i in np.random.default_rng(seed).permutation(len(units))]
    k = (len(order) + 1) // 2
    return sorted(order[:k]), sorted(order[k:])


@dataclass
class Unit:
    """One fit unit (a GT object or a scanned room) and its scored scenes per grid point."""

    id: str
    split: str
    group: str
    scenes: dict  # grid point (weight or RULES) -> list of EvalScene


def cross_validate(units: Sequence[Unit], grid: Sequence[float], seed: int, tolerance: float = 0.0,
                   tiebreak: dict[float, float] | None = None) -> dict:
    """Split-half (both ways) and leave-one-group-out; per fold the weight chosen on the fitted
    units and the held-out units' metrics at that weight, at the rules alone and at every weight."""

    def pooled(us: Sequence[Unit], point) -> dict:
        return metrics([s for u in us for s in u.scenes[point]])

    cache: dict = {}

    def fit_score(us: Sequence[Unit], w: float) -> float:
        key = (tuple(u.id for u in us), w)
        if key not in cache:
            cache[key] = objective(pooled(us, w))
        return cache[key]

    by_id = {u.id: u for u in units}
    a, b = split_halves([u.id for u in units], seed)
    halves = []
    for fit_ids, test_ids in ((a, b), (b, a)):
        fit_u, test_u = [by_id[i] for i in fit_ids], [by_id[i] for i in test_ids]
        w = choose(grid, lambda x: fit_score(fit_u, x), tolerance, tiebreak)
        halves.append({"fit_units": fit_ids, "held_out_units": test_ids, "chosen": w,
                       "fit_objective": round(fit_score(fit_u, w), 2),
                       "held_out": {"chosen": pooled(test_u, w), RULES: pooled(test_u, RULES),
                                    "per_weight": {str(x): round(objective(pooled(test_u, x)), 2) for x in grid}}})
    groups = sorted({u.group for u in units})
    folds, held_scenes = [], []
    for g in groups:
        fit_u = [u for u in units if u.group != g]
        test_u = [u for u in units if u.group == g]
        w = choose(grid, lambda x: fit_score(fit_u, x), tolerance, tiebreak) if fit_u else grid[0]
        folds.append({"group": g, "units": [u.id for u in test_u], "chosen": w})
        held_scenes += [s for u in test_u for s in u.scenes[w]]
    return {"split_half": {"seed": seed, "halves": halves},
            "leave_one_group_out": {"folds": folds, "held_out_pooled": metrics(held_scenes),
                                    "rules_pooled": pooled(units, RULES)}}


# ------------------------------------------------------------------------------------------------
# predictions: the decoder and the rules once per object, merged per grid point
# ------------------------------------------------------------------------------------------------
class PairMethod:
    """A ``funart.pipeline.methods`` method that predicts each O-Voxel once with the decoder alone
    and once with the rules, remembers both, and returns their merge under ``self.point``
    (a weight for the setting's field, or ``RULES``): so accuracy.py's loops score any weight
    without predicting again."""

    name = "funart+geometric"

    def __init__(self, decoder, field: str, min_score: float = 0.0):
        from funart.pipeline.methods import RulesMethod

        self.decoder, self.rules, self.field, self.min_score = decoder, RulesMethod(), field, min_score
        self.point: float | str = 1.0
        self.pairs: dict[tuple, tuple] = {}

    def _key(self, ovoxel, name: str, surface: str) -> tuple:
        return name, surface, hashlib.sha1(np.ascontiguousarray(ovoxel.coords).tobytes()).hexdigest()

    def predict(self, ovoxel, name, category, T_world_obj=None, surface="auto", gt=None):
        key = self._key(ovoxel, name, surface)
        if key not in self.pairs:
            dec = self.decoder.predict(ovoxel, name, category, T_world_obj, surface)
            self.pairs[key] = (dec, self.rules.predict(ovoxel, name, category, T_world_obj, surface))
        dec, rules = self.pairs[key]
        if self.point == RULES:
            return rules
        if len(ovoxel) < self.decoder.predictor.config.min_voxels:  # DecoderMethod does not merge below that either
            return dec
        return merge_predictions(dec, rules, dataclasses.replace(MergeConfig(), **{self.field: float(self.point)}), self.min_score)

    def describe(self) -> dict:
        return {**self.decoder.describe(), "name": self.name, "fitted_field": self.field}


def _memo(fn):
    memo: dict = {}

    def wrapped(*a):
        key = tuple(str(x) for x in a)  # items, paths and the (fixed) options
        if key not in memo:
            memo[key] = fn(*a)
        return memo[key]

    return wrapped


def collect(acc, split, setting: str, method: PairMethod, points: Sequence, args) -> list[Unit]:
    """Score every unit of ``split`` in ``setting`` at every grid point (predictions made once)."""
    ns = argparse.Namespace(limit=args.limit, resolution=args.resolution or SETTINGS[setting][1], repair=False, rescore_sim=False,
                            cache=args.cache, device=args.device, min_frames=3)
    run = acc.run_gt_objects if setting == "gt-objects" else acc.run_reconstructed
    units: dict[str, Unit] = {}
    for point in points:
        method.point = point
        t0 = time.perf_counter()
        res = run(split, method, ns)
        if res.errors:
            raise InputError(f"fit_merge: {split.name} {setting}: {len(res.errors)} errors, first: {res.errors[0]}")
        items = split.objects if setting == "gt-objects" else split.scenes
        groups = {it.id: (it.category if setting == "gt-objects" else it.id) for it in items}
        for it, scene in zip(res.items, res.scenes):
            u = units.setdefault(it["id"], Unit(f"{split.name}/{it['id']}", split.name, f"{split.name}/{groups[it['id']]}"
                                                if setting == "reconstructed" else groups[it["id"]], {}))
            u.scenes[point] = [scene]
        log.info("%s %s at %s: %d units (%.1f s)", split.name, setting, point, len(res.scenes), time.perf_counter() - t0)
    return list(units.values())


def grid_table(units: Sequence[Unit], points: Sequence) -> dict:
    """Per grid point: the metrics on all units and per split, and the objective on all."""
    table = {}
    for p in points:
        row = {"all": metrics([s for u in units for s in u.scenes[p]])}
        for name in sorted({u.split for u in units}):
            row[name] = metrics([s for u in units if u.split == name for s in u.scenes[p]])
        row["objective"] = round(objective(row["all"]), 2)
        table[str(p)] = row
    return table


def fit_setting(units: list[Unit], grid: Sequence[float], seed: int, current: float, tolerance: float = 0.0,
                tiebreak_units: Sequence[Unit] = ()) -> dict:
    """The grid's metrics (all units, per split), the chosen weight and the cross-validation;
    ``tiebreak_units`` (another split's units, scored at the same points) break ties."""
    table = grid_table(units, [RULES, *grid])
    tb_table = grid_table(tiebreak_units, [RULES, *grid]) if tiebreak_units else None
    tiebreak = {w: tb_table[str(w)]["objective"] for w in grid} if tb_table else None
    chosen = choose(grid, lambda w: table[str(w)]["objective"], tolerance, tiebreak)
    return {"units": [u.id for u in units], "grid": table, "chosen": chosen, "current_default": current, "tolerance": tolerance,
            "rules_alone_beats_chosen": table[RULES]["objective"] > table[str(chosen)]["objective"],
            "tiebreak": None if tb_table is None else {"units": [u.id for u in tiebreak_units], "grid": tb_table},
            "cross_validation": cross_validate(units, grid, seed, tolerance, tiebreak)}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--splits", default="pm-val,pm-extra-val", help="comma-separated splits to fit on (names or split .json files)")
    ap.add_argument("--settings", default="gt-objects,reconstructed", help=f"comma-separated, of {list(SETTINGS)}")
    ap.add_argument("--grid", default=",".join(map(str, DEFAULT_GRID)), help="decoder weights to try, each in (0, 1]")
    ap.add_argument("--tiebreak-splits", default="", help="comma-separated splits whose objective picks among the tied weights "
                    "(e.g. funart-synth-val: real shapes first, procedural second); not part of the fit or its cross-validation")
    ap.add_argument("--tolerance", type=float, default=0.0, help="weights within this many objective points of the best are tied")
    ap.add_argument("--none-class", choices=("discard", "rank"), default="discard", help="the decoder's InferenceConfig.none_class")
    ap.add_argument("--seed", type=int, default=0, help="split-half shuffle")
    ap.add_argument("--smoke", action="store_true", help="the splits' small smoke subsets")
    ap.add_argument("--limit", type=int, default=None, help="at most this many items per split and setting")
    add_predictor_options(ap, only=("device", "backbone", "weights", "preset"), device="cpu")
    ap.add_argument("--resolution", type=int, default=None, help="one O-Voxel resolution for every setting (default 128 GT objects, 64 scans)")
    ap.add_argument("--cache", type=Path, required=True, help="captures / maps / features cache (as accuracy.py's --cache)")
    ap.add_argument("--out", type=Path, required=True, help="the fit record (.json)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, format="%(message)s")
    try:
        grid = sorted({float(x) for x in args.grid.split(",") if x.strip()})
    except ValueError:
        raise InputError(f"--grid {args.grid!r}: expected comma-separated numbers") from None
    for w in grid:
        MergeConfig(decoder_weight_mesh=w)  # (0, 1] or one clear line
    if not (math.isfinite(args.tolerance) and args.tolerance >= 0):
        raise InputError(f"--tolerance {args.tolerance}: expected a number >= 0 (objective points)")
    settings = [s.strip() for s in args.settings.split(",") if s.strip()]
    bad = [s for s in settings if s not in SETTINGS]
    if bad or not settings:
        raise InputError(f"--settings {args.settings!r}: expected some of {list(SETTINGS)}")

    from funart.eval.splits import load_split
    from funart.model.inference import InferenceConfig
    from funart.pipeline.methods import DecoderMethod

    import accuracy as acc  # benchmarks/accuracy.py: its loops score every grid point

    acc._reconstruct = _memo(acc._reconstruct)  # one map per room for the whole grid
    inference = InferenceConfig(min_score=0.0, none_class=args.none_class)
    decoder = DecoderMethod.load(args.weights, args.backbone, args.preset, args.device, decoder_only=True,
                                 cache_dir=args.cache / "features", inference=inference)
    splits = [load_split(s.strip(), smoke=args.smoke) for s in args.splits.split(",") if s.strip()]
    tb_splits = [load_split(s.strip(), smoke=args.smoke) for s in args.tiebreak_splits.split(",") if s.strip()]
    for split in [*splits, *tb_splits]:  # the GT scenes and captures once for the whole grid too
        for name in ("materialise_scene", "sequence"):
            object.__setattr__(split, name, _memo(getattr(split, name)))
    t0 = time.perf_counter()
    record: dict = {"schema": "funart.merge_fit", "version": 1, "objective": OBJECTIVE,
                    "meta": {"command": " ".join(shlex.quote(a) for a in ["fit_merge.py", *argv]),
                             "git_commit": git_sha(short=False), "git_dirty": git_dirty(),
                             "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                             "machine": {"node": platform.node(), "platform": platform.platform(), "cpus": os.cpu_count()},
                             "splits": [s.describe() for s in splits], "tiebreak_splits": [s.describe() for s in tb_splits],
                             "decoder": decoder.describe(),
                             "inference": dataclasses.asdict(inference), "grid": grid,
                             "kept": {k: v for k, v in dataclasses.asdict(MergeConfig()).items() if k not in {f for f, _ in SETTINGS.values()}}},
                    "settings": {}}
    current = dataclasses.asdict(MergeConfig())
    for setting in settings:
        field, resolution = SETTINGS[setting]
        points = sorted({*grid, current[field]})  # today's default is always scored: the record's "before"
        method = PairMethod(decoder, field)
        units, tb_units = [], []
        for split in splits:
            units += collect(acc, split, setting, method, [RULES, *points], args)
        for split in tb_splits:
            tb_units += collect(acc, split, setting, method, [RULES, *points], args)
        if not units:
            raise InputError(f"fit_merge: no units in {setting} for splits {args.splits!r}")
        entry = fit_setting(units, points, args.seed, current[field], args.tolerance, tb_units)
        entry.update(field=field, resolution=args.resolution or resolution)
        record["settings"][setting] = entry
        log.info("%s: %s = %s (objective %.2f; rules alone %.2f)", setting, field, entry["chosen"],
                 entry["grid"][str(entry["chosen"])]["objective"], entry["grid"][RULES]["objective"])
    record["chosen"] = {SETTINGS[s][0]: e["chosen"] for s, e in record["settings"].items()}
    record["meta"]["seconds"] = round(time.perf_counter() - t0, 1)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps(record, indent=1) + "\n")
    print(json.dumps({"chosen": record["chosen"], "seconds": record["meta"]["seconds"], "out": str(args.out)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
