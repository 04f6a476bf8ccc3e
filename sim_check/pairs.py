"""Overlapping geom pairs over a sweep: how deep each pair overlaps at rest, at most, and where.

``PairTracker`` is fed the overlapping contacts of every evaluated state of one joint
(``JointProbe.evaluate``) and keeps, per (moving geom, partner geom) pair, its overlap at the
start state, its deepest overlap and the joint value there, and its largest overlap beyond rest.
Vectorised: a mask-only part made of O-Voxel cells overlaps its parent in hundreds of pairs.
``JointSweep.partners`` reduces the records to the worst penetration per partner body.
``PairReference`` holds the pairs' signed distances at the start state, which the sweep
measures penetration against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funart.sim_check.model import PARTNER_CLASSES


@dataclass(frozen=True)
class PairPenetration:
    """The overlap of one moving geom with one partner geom over a sweep (m; value in joint units).

    rest_m: overlap at the start state (0 when apart); max_m: the deepest overlap seen, at joint
    value ``value``; excess_m: the largest overlap beyond rest, or beyond the two bodies' authored
    rest overlap where that is deeper (what the sweep counts as collision).
    """

    geom: str
    partner_geom: str
    partner: str
    partner_class: str
    rest_m: float
    max_m: float
    value: float
    excess_m: float


class PairTracker:
    """Per pair: sorted keys ``own * G + partner`` (P,) int64 and rows [rest, max, value, excess] (P, 4)."""

    def __init__(self, ngeom: int):
        self.ngeom = int(ngeom)
        self.keys, self.stats = np.zeros(0, dtype=np.int64), np.zeros((0, 4))

    def update(self, value: float, own: np.ndarray, partner: np.ndarray, dist: np.ndarray, rest: np.ndarray, excess: np.ndarray) -> None:
        """Record one state's overlapping contacts: (n,) geom ids, signed distance (< 0), rest
        distance of the pair (+inf when apart at rest) and excess penetration, m."""
        keys = own.astype(np.int64) * self.ngeom + partner
        depth = -dist
        order = np.lexsort((-depth, keys))  # by pair, deepest first
        keys, depth, rest, excess = keys[order], depth[order], rest[order], excess[order]
        first = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]])
        keys, depth, rest = keys[first], depth[first], np.where(np.isfinite(rest[first]), np.maximum(-rest[first], 0.0), 0.0)
        excess = np.maximum(np.maximum.reduceat(excess, first), 0.0)
        idx = np.searchsorted(self.keys, keys)
        hit = idx < len(self.keys)
        hit[hit] = self.keys[idx[hit]] == keys[hit]
        i, d = idx[hit], depth[hit]
        deeper = d > self.stats[i, 1]
        self.stats[i[deeper], 1], self.stats[i[deeper], 2] = d[deeper], float(value)
        self.stats[i, 3] = np.maximum(self.stats[i, 3], excess[hit])
        new = ~hit
        if new.any():
            rows = np.column_stack([rest[new], depth[new], np.full(int(new.sum()), float(value)), excess[new]])
            keys_all = np.concatenate([self.keys, keys[new]])
            o = np.argsort(keys_all, kind="stable")
            self.keys, self.stats = keys_all[o], np.concatenate([self.stats, rows])[o]

    def records(self, sim, partner_class: np.ndarray) -> tuple[PairPenetration, ...]:
        """The pairs as ``PairPenetration`` (names from ``sim``), deepest first, ties by pair."""
        G, names, labels = self.ngeom, sim.geom_names, sim.partner_labels()
        classes = [PARTNER_CLASSES[c] if c >= 0 else "" for c in partner_class.tolist()]
        order = np.lexsort((self.keys, -self.stats[:, 1]))
        keys, stats = self.keys[order], self.stats[order].tolist()
        return tuple(PairPenetration(names[g], names[p], labels[p], classes[p], *row)
                     for g, p, row in zip((keys // G).tolist(), (keys % G).tolist(), stats))


class PairReference:
    """Signed distances of the geom pairs in contact (within the probe) at a reference state.

    keys: (P,) int64 sorted pair keys ``min(g) * G + max(g)``; dist: (P,) float, m.
    """

    def __init__(self, geoms: np.ndarray, dist: np.ndarray, ngeom: int):
        self.ngeom = int(ngeom)
        if len(dist) == 0:
            self.keys, self.dist = np.zeros(0, dtype=np.int64), np.zeros(0)
            return
        keys = pair_keys(geoms, ngeom)
        uniq, inv = np.unique(keys, return_inverse=True)
        best = np.full(len(uniq), np.inf)
        np.minimum.at(best, inv, dist)
        self.keys, self.dist = uniq, best

    @classmethod
    def at_current_state(cls, sim) -> "PairReference":
        g, dist = sim.collide()
        return cls(g, dist, sim.model.ngeom)

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """(n,) rest distance of each pair key, +inf for pairs not in contact at the reference."""
        out = np.full(len(keys), np.inf)
        if len(self.keys) == 0 or len(keys) == 0:
            return out
        idx = np.clip(np.searchsorted(self.keys, keys), 0, len(self.keys) - 1)
        hit = self.keys[idx] == keys
        out[hit] = self.dist[idx[hit]]
        return out


def pair_keys(geoms: np.ndarray, ngeom: int) -> np.ndarray:
    g = np.asarray(geoms, dtype=np.int64).reshape(-1, 2)
    return np.minimum(g[:, 0], g[:, 1]) * int(ngeom) + np.maximum(g[:, 0], g[:, 1])
