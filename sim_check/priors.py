"""How parts of each kind move: a prior over motion classes given the part's label and object category.

A door that slides along its hinge, a drawer that swings like a door or a knob that tumbles
touch nothing a sweep could hit; what is wrong with them is that parts of that kind never move
that way. ``MotionPrior`` counts the motion classes (``plausibility.motion_class``) of
ground-truth joints per (category, label) and per label, and scores a joint by

    P(class | category, label) = (n(c, l, class) + a * P(class | label)) / (n(c, l) + a)
    P(class | label)           = (n(l, class) + a * P(class)) / (n(l) + a)
    P(class)                   = (n(class) + 1) / (n + number of classes)

(Dirichlet smoothing with back-off, a = ``smoothing``), so an unseen category falls back on the
label and an unseen label on the classes overall. A part seen from several faces
(``PartGeometry.normals``) takes its most probable class.

The shipped table ``sim_check/motion_prior.json`` is fitted on training objects only: procedural
objects of every category at training seeds and the PartNet-Mobility objects outside pm-val and
pm-extra-val, movable parts and jointed FIEs alike
(``python -m funart.sim_check.priors --out sim_check/motion_prior.json``).
"""

from __future__ import annotations

import argparse
import json
import logging
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from funart.errors import ConfigError, listed
from funart.fsio import atomic_write_text, read_json
from funart.sim_check.plausibility import MOTION_CLASSES

log = logging.getLogger(__name__)

PRIOR_FILE = Path(__file__).with_name("motion_prior.json")


@dataclass(frozen=True)
class MotionPrior:
    """Counts of motion classes: ``by_label[label][class]`` and ``by_category[category][label][class]``."""

    by_label: Mapping[str, Mapping[str, int]] = field(default_factory=dict)
    by_category: Mapping[str, Mapping[str, Mapping[str, int]]] = field(default_factory=dict)
    smoothing: float = 2.0
    info: Mapping = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.smoothing > 0:
            raise ConfigError(f"MotionPrior.smoothing: expected a positive number, got {self.smoothing!r}")
        for where, table in [("by_label", self.by_label)] + [(f"by_category[{c}]", t) for c, t in self.by_category.items()]:
            for label, counts in table.items():
                bad = set(counts) - set(MOTION_CLASSES)
                if bad:
                    raise ConfigError(f"MotionPrior.{where}[{label}]: unknown motion classes {listed(sorted(bad))}, expected {listed(MOTION_CLASSES)}")

    def _overall(self) -> dict[str, float]:
        total = Counter()
        for counts in self.by_label.values():
            total.update(counts)
        n = sum(total.values())
        return {c: (total[c] + 1.0) / (n + len(MOTION_CLASSES)) for c in MOTION_CLASSES}

    def probability(self, motion: str, label: str, category: str | None = None) -> float:
        """P(motion class | category, label) with back-off (module docstring)."""
        if motion not in MOTION_CLASSES:
            raise ConfigError(f"unknown motion class {motion!r}, expected one of {listed(MOTION_CLASSES)}")
        a = self.smoothing
        p = self._overall()[motion]
        counts = self.by_label.get(label)
        if counts:
            p = (counts.get(motion, 0) + a * p) / (sum(counts.values()) + a)
        counts = self.by_category.get(category or "", {}).get(label)
        if counts:
            p = (counts.get(motion, 0) + a * p) / (sum(counts.values()) + a)
        return float(p)

    def best(self, motions: Iterable[str], label: str, category: str | None = None) -> tuple[str, float]:
        """(the most probable of ``motions``, its probability)."""
        scored = [(m, self.probability(m, label, category)) for m in motions]
        return max(scored, key=lambda t: t[1])

    @classmethod
    def fit(cls, samples: Iterable[tuple[str, str, str]], smoothing: float = 2.0, info: Mapping | None = None) -> "MotionPrior":
        """From (category, label, motion class) triples of ground-truth joints."""
        by_label: dict[str, Counter] = {}
        by_category: dict[str, dict[str, Counter]] = {}
        for category, label, motion in samples:
            by_label.setdefault(label, Counter())[motion] += 1
            by_category.setdefault(category, {}).setdefault(label, Counter())[motion] += 1
        return cls({k: dict(v) for k, v in sorted(by_label.items())},
                   {c: {k: dict(v) for k, v in sorted(t.items())} for c, t in sorted(by_category.items())}, smoothing, dict(info or {}))

    def to_dict(self) -> dict:
        return {"schema": "funart.sim_check.motion_prior", "version": 1, "smoothing": self.smoothing, "info": dict(self.info),
                "by_label": {k: dict(v) for k, v in self.by_label.items()},
                "by_category": {c: {k: dict(v) for k, v in t.items()} for c, t in self.by_category.items()}}

    def save(self, path: str | Path = PRIOR_FILE) -> None:
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, sort_keys=True) + "\n")


def load_prior(path: str | Path | None = None) -> MotionPrior:
    """The motion prior in ``path`` (default the shipped sim_check/motion_prior.json; an empty,
    uninformative prior when that file is missing)."""
    path = Path(path) if path is not None else PRIOR_FILE
    if path == PRIOR_FILE and not path.is_file():
        return MotionPrior(info={"note": "motion_prior.json missing: uninformative prior"})
    d = read_json(path, "motion prior", ConfigError)
    try:
        return MotionPrior(d.get("by_label", {}), d.get("by_category", {}), float(d.get("smoothing", 2.0)), d.get("info", {}))
    except (TypeError, ValueError, AttributeError) as exc:
        raise ConfigError(f"{path}: malformed motion prior: {exc}") from exc


def ground_truth_samples(objects) -> list[tuple[str, str, str]]:
    """(category, label, motion class) of every movable ground-truth joint of ``objects``: the
    movable parts' and the jointed FIEs' (a knob, button or rocker is judged against this prior
    by its own label, ``runner.check_fies``), each FIE on its face region as the check sees it
    (``fies.fie_view``)."""
    from funart.sim_check.fies import fie_view
    from funart.sim_check.plausibility import PartGeometry, motion_classes

    out = []
    for obj in objects:
        view = fie_view(obj, "mujoco") if obj.jointed_fies else None
        for o, names in ((obj, [p.name for p in obj.movable_parts]), (view.obj if view else obj, view.parts if view else [])):
            cache: dict = {}
            for name in names:
                part = o.part(name)
                if part.joint.type == "fixed":
                    continue
                g = PartGeometry.of(o, name, points=cache)
                if g is None:
                    continue
                out.append((obj.category, part.label, motion_classes(part.joint, g)[0]))
    return out


def training_objects(seeds: Iterable[int], partnet_root: Path | None, extra_root: Path | None = None) -> list:
    """Procedural objects of every category at ``seeds``, the PartNet-Mobility objects of
    ``partnet_root`` outside pm-val and those of ``extra_root`` (partnet-mobility-extra) outside
    pm-extra-val (none from a root that is absent)."""
    from funart.eval.splits import PM_EXTRA_HELDOUT_IDS, PM_HELDOUT_IDS
    from funart.procgen import CATEGORIES, generate_object

    objects = [generate_object(c, int(s), name=f"{c}_{s}") for c in CATEGORIES for s in seeds]
    for root, held_out in ((partnet_root, PM_HELDOUT_IDS), (extra_root, PM_EXTRA_HELDOUT_IDS)):
        if root is None or not (root / "INDEX.tsv").is_file():
            continue
        from funart.datasets.partnet_mobility import load_partnet_mobility, read_index

        for entry in read_index(root):
            if entry.id in held_out:
                continue
            objects.append(load_partnet_mobility(root / entry.id, name=f"pm_{entry.id}"))
    return objects


def main(argv: list[str] | None = None) -> int:
    from funart.eval.splits import PARTNET_DIR, PARTNET_EXTRA_DIR

    p = argparse.ArgumentParser(description="Fit the motion prior (sim_check/motion_prior.json) on training objects.")
    p.add_argument("--seeds", type=int, nargs="+", default=list(range(12)), help="procedural seeds per category (default 0..11, the predictor's training seeds)")
    p.add_argument("--partnet", type=Path, default=PARTNET_DIR, help="PartNet-Mobility root (its pm-val objects are left out)")
    p.add_argument("--partnet-extra", type=Path, default=PARTNET_EXTRA_DIR, help="partnet-mobility-extra root (its pm-extra-val objects are left out)")
    p.add_argument("--out", type=Path, default=PRIOR_FILE)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    objects = training_objects(args.seeds, args.partnet, args.partnet_extra)
    samples = ground_truth_samples(objects)
    prior = MotionPrior.fit(samples, info={"objects": len(objects), "joints": len(samples), "procgen_seeds": args.seeds,
                                          "partnet": "all outside pm-val and pm-extra-val" if any(o.name.startswith("pm_") for o in objects) else "none",
                                          "joints_of": "movable parts and jointed FIEs (scene model v2)"})
    prior.save(args.out)
    print(f"fitted on {len(samples)} joints of {len(objects)} objects; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
