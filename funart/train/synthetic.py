"""Synthetic training examples with planted structure, for tests, smoke runs and benchmarks.

Not a stand-in for real data: boxes in the canonical frame whose front face (-Y) carries doors
(revolute about z at a vertical edge) and drawers (prismatic along -y), each with a handle FIE,
and sometimes a button on the base's top. Features are noise plus planted channels (door,
drawer, handle indicators and a per-part code), so a working model can learn them quickly.
"""

from __future__ import annotations

import numpy as np

from funart.model.config import FUNCTIONAL, PRISMATIC, ROTATIONAL, fine_label_index
from funart.model.targets import InstanceTargets
from funart.model.tokens import ObjectTokens
from funart.train.data import TrainingExample

_FACES = (  # (axis of the normal, sign)
    (0, -1), (0, 1), (1, -1), (1, 1), (2, -1), (2, 1),
)


def _box_surface(rng: np.random.Generator, half: np.ndarray, n: int) -> np.ndarray:
    areas = np.array([np.prod(np.delete(2 * half, a)) for a, _ in _FACES])
    face = rng.choice(len(_FACES), size=n, p=areas / areas.sum())
    pts = rng.uniform(-half, half, size=(n, 3))
    for i, (a, s) in enumerate(_FACES):
        pts[face == i, a] = s * half[a]
    return pts


def synthetic_example(rng: np.random.Generator, name: str, f0_dim: int = 64, z_dim: int = 32, n_points: int = 600, n_latent: int = 64) -> TrainingExample:
    """One box-shaped object with 1-2 movable parts on its front face and their handles."""
    if f0_dim < 4:
        raise ValueError(f"synthetic_example: f0_dim must be >= 4 (planted channels), got {f0_dim}")
    size = rng.uniform(0.5, 1.0, 3)
    half = size / size.max() / 2.0
    pts = _box_surface(rng, half, n_points)
    front = np.isclose(pts[:, 1], -half[1])
    layout = rng.integers(3)  # 0: one door, 1: two doors side by side, 2: drawer above a door
    x0, x1, z0, z1 = -half[0] + 0.02, half[0] - 0.02, -half[2] + 0.02, half[2] - 0.02
    xm, zm = (x0 + x1) / 2, (z0 + z1) / 2
    regions = {0: [("door", x0, x1, z0, z1)], 1: [("door", x0, xm, z0, z1), ("door", xm, x1, z0, z1)], 2: [("drawer", x0, x1, zm, z1), ("door", x0, x1, z0, zm)]}[int(layout)]

    classes, labels, axes, origins, limits = [], [], [], [], []
    part_id = np.full(n_points, -1)
    handle_pts, handle_owner = [], []
    for kind, a0, a1, b0, b1 in regions:
        g = len(classes)
        inside = front & (pts[:, 0] > a0) & (pts[:, 0] < a1) & (pts[:, 2] > b0) & (pts[:, 2] < b1)
        part_id[inside] = g
        labels.append(fine_label_index(False, kind))
        if kind == "door":
            hinge_left = bool(rng.integers(2))
            xh = a0 if hinge_left else a1
            classes.append(ROTATIONAL)
            axes.append((0.0, 0.0, 1.0))
            origins.append((xh, -half[1], (b0 + b1) / 2))
            limits.append((-rng.uniform(1.4, 2.0), 0.0) if hinge_left else (0.0, rng.uniform(1.4, 2.0)))
            hx = a1 - 0.06 if hinge_left else a0 + 0.06
            hz = (b0 + b1) / 2
            handle = (hx - 0.015, hx + 0.015, hz - 0.08, hz + 0.08)
        else:
            classes.append(PRISMATIC)
            axes.append((0.0, -1.0, 0.0))
            origins.append(((a0 + a1) / 2, -half[1], (b0 + b1) / 2))
            limits.append((0.0, rng.uniform(0.4, 0.8) * 2 * half[1]))
            hx, hz = (a0 + a1) / 2, (b0 + b1) / 2
            handle = (hx - 0.08, hx + 0.08, hz - 0.015, hz + 0.015)
        hp = np.column_stack([rng.uniform(handle[0], handle[1], 16), np.full(16, -half[1] - 0.02), rng.uniform(handle[2], handle[3], 16)])
        handle_pts.append(hp)
        handle_owner.append(g)

    pts_all = [pts]
    part_all, fie_all = [part_id], [np.full(n_points, -1)]

    def add_fie(fie_pts: np.ndarray, label: str, owner: int) -> None:
        """A jointless functional element of ``fie_pts`` on part ``owner`` (-1: the base)."""
        g = len(classes)
        classes.append(FUNCTIONAL)
        labels.append(fine_label_index(True, label))
        axes.append((0.0, 0.0, 0.0))
        origins.append((0.0, 0.0, 0.0))
        limits.append((np.nan, np.nan))
        pts_all.append(fie_pts)
        part_all.append(np.full(len(fie_pts), owner))
        fie_all.append(np.full(len(fie_pts), g))

    for hp, owner in zip(handle_pts, handle_owner):
        add_fie(hp, "handle", owner)
    if rng.random() < 0.5:  # a button on the base's top
        centre = rng.uniform(-half[:2] + 0.1, half[:2] - 0.1)
        bp = np.column_stack([centre[0] + rng.uniform(-0.03, 0.03, 12), centre[1] + rng.uniform(-0.03, 0.03, 12), np.full(12, half[2] + 0.01)])
        add_fie(bp, "button", -1)

    pos = np.concatenate(pts_all)
    part_instance, fie_instance = np.concatenate(part_all), np.concatenate(fie_all)
    classes_a = np.array(classes)
    f0 = rng.normal(0.0, 0.2, (len(pos), f0_dim))
    is_part = part_instance >= 0
    f0[is_part, 0] += classes_a[part_instance[is_part]] == ROTATIONAL
    f0[is_part, 1] += classes_a[part_instance[is_part]] == PRISMATIC
    f0[fie_instance >= 0, 2] += 1.0
    codes = rng.normal(0.0, 0.7, (len(classes), f0_dim - 3))
    f0[is_part, 3:] += codes[part_instance[is_part]]
    z_pos = rng.uniform(-half, half, (n_latent, 3))
    z = rng.normal(0.0, 0.2, (n_latent, z_dim))
    z[:, 0] += z_pos[:, 1] < -half[1] / 2  # latents near the front
    instances = InstanceTargets(classes_a, np.array(labels), np.array(axes), np.array(origins), np.array(limits))
    tokens = ObjectTokens(f0, pos, z, z_pos)
    return TrainingExample(name, tokens, part_instance, fie_instance, instances)


def synthetic_examples(n: int, seed: int = 0, **kwargs) -> list[TrainingExample]:
    """``n`` synthetic examples, deterministic given ``seed``."""
    rng = np.random.default_rng(seed)
    return [synthetic_example(rng, f"synthetic{i}", **kwargs) for i in range(n)]
