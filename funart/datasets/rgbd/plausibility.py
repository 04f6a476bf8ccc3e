"""Is a sequence plausible before fusing it? Depth units, pose convention, up axis, coverage.

A wrong depth scale within a few x or a pose file in another convention still reads cleanly,
frame by frame, and fuses into an empty or shrunken map. What exposes them is geometry across
views: the depth of one frame, moved by the poses into an overlapping frame, must land on that
frame's depth. ``check_plausibility`` samples up to ``max_pairs`` pairs of overlapping frames
(optical axes within ``PAIR_MAX_ANGLE_DEG``, camera centres about ``PAIR_BASELINE_M`` apart) and
measures the fraction of one frame's depth points that the other confirms (within
``AGREE_REL`` of the depth), for the poses as read and for the alternatives a user could have
meant: depth scaled by 1/8 .. 8x, world-to-camera instead of camera-to-world, OpenGL camera axes
(y up, looking down -z). The agreement tolerance is relative, so a pure rotation cannot tell
scales apart; a baseline of a few percent of the depth can.

It also measures the median valid depth, the fraction of valid depth, the scene extent (the
2-98 percentile box of the back-projected points), the camera-centre spread, and whether the
cameras' horizon agrees with Z up. Each finding names the likely cause and what was measured;
``require_plausible`` stops with them (``--force`` proceeds with a warning).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field

import numpy as np

from funart.datasets.rgbd.poses import estimate_up
from funart.datasets.rgbd.sequence import RGBDSequence
from funart.errors import InputError

log = logging.getLogger(__name__)

PAIR_MAX_ANGLE_DEG = 25.0
PAIR_BASELINE_M = 0.3
AGREE_REL = 0.03
POINTS_PER_FRAME = 4000
SCALES = tuple(float(2.0 ** (k / 2)) for k in range(-6, 7))
"""Depth scale factors tried on a coarse grid (1/8 .. 8x); the best one is then refined in 2^(1/16) steps."""
CONVENTIONS = ("as read", "world-to-camera", "OpenGL camera axes", "world-to-camera, OpenGL camera axes")
CLEARLY_BETTER = 0.1  # an alternative must confirm this many more points (absolute) ...
CLEARLY_RATIO = 1.25  # ... and this many times as many, to be called the likely cause
SCALE_OK = (0.8, 1.25)  # a best depth factor inside this range is no finding
MIN_AGREEMENT = 0.1
DEPTH_RANGE_M = (0.1, 10.0)
MIN_VALID_FRACTION = 0.05
MAX_SPREAD_M = 200.0
MAX_EXTENT_M = 100.0
MAX_UP_TILT_DEG = 30.0
KNOWN_SCALES = {1000.0: "millimetres: ScanNet, ScanNet++, FunArt", 5000.0: "TUM RGB-D", 6553.5: "Replica"}


class ImplausibleSequenceError(InputError):
    """The sequence reads cleanly but would fuse into a wrong map (units, pose convention, up axis)."""


@dataclass(frozen=True)
class PlausibilityReport:
    """What ``check_plausibility`` measured (lengths in m) and what it concluded.

    agreement: fraction of sampled depth points confirmed by the paired frame, poses and depth as
    read (None without usable pairs). best_*: the hypothesis that agreed most. scale_observable:
    the pairs' baselines let the agreement tell depth scales apart. problems: one sentence per
    finding (empty = plausible).
    """

    frames_sampled: int
    pairs: int
    valid_fraction: float
    median_depth_m: float | None
    scene_extent_m: float | None
    pose_spread_m: float
    median_baseline_m: float | None
    agreement: float | None
    best_convention: str | None
    best_scale: float | None
    best_agreement: float | None
    scale_observable: bool
    up_tilt_deg: float | None
    problems: tuple[str, ...] = field(default_factory=tuple)

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict:
        return asdict(self)


def _invert(T: np.ndarray) -> np.ndarray:
    out = np.tile(np.eye(4), (len(T), 1, 1))
    R = np.transpose(T[:, :3, :3], (0, 2, 1))
    out[:, :3, :3] = R
    out[:, :3, 3] = -np.einsum("nij,nj->ni", R, T[:, :3, 3])
    return out


def _conventions(poses: np.ndarray, T_zup_world: np.ndarray) -> list[np.ndarray]:
    """The poses under each of ``CONVENTIONS``. Inverting happens in the layout's own world (before the
    reader's Z-up rotation), where the file's numbers live."""
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    inv = _invert(np.einsum("ij,njk->nik", np.linalg.inv(T_zup_world), poses))
    return [poses, inv, poses @ flip, inv @ flip]


def _pairs(poses: np.ndarray, max_pairs: int) -> list[tuple[int, int]]:
    n = len(poses)
    if n < 2:
        return []
    z = poses[:, :3, 2]
    c = poses[:, :3, 3]
    out = []
    for i in np.unique(np.linspace(0, n - 1, min(max_pairs, n)).round().astype(int)):
        ang = np.degrees(np.arccos(np.clip(z @ z[i], -1, 1)))
        dist = np.linalg.norm(c - c[i], axis=1)
        ang[i] = np.inf
        near = np.flatnonzero(ang <= PAIR_MAX_ANGLE_DEG)
        j = near[np.argmin(np.abs(dist[near] - PAIR_BASELINE_M))] if len(near) else int(np.argmin(ang))
        out.append((int(i), int(j)))
    return out


def _agreement(src, dst, T_src: np.ndarray, T_dst: np.ndarray, intr, s: float) -> tuple[int, int]:
    """(confirmed, total) sampled points of ``src`` (pixels (N, 2), depth (N,)) against ``dst``'s depth map."""
    (uv, d), depth_dst = src, dst
    rays = np.stack([(uv[:, 0] - intr.cx) / intr.fx, (uv[:, 1] - intr.cy) / intr.fy, np.ones(len(d))], axis=1)
    p = rays * (s * d)[:, None]
    T = np.linalg.inv(T_dst) @ T_src
    q = p @ T[:3, :3].T + T[:3, 3]
    z = q[:, 2]
    u, v, inside = intr.project(q, 1e-6)
    dd = np.zeros(len(d))
    dd[inside] = depth_dst[v[inside], u[inside]]
    ok = inside & (dd > 0) & (np.abs(s * dd - z) <= AGREE_REL * z)
    return int(ok.sum()), len(d)


def check_plausibility(seq: RGBDSequence, max_pairs: int = 10, check_up: bool = True) -> PlausibilityReport:
    """Measure ``seq`` (loads at most 2 ``max_pairs`` frames); see the module docstring."""
    poses = np.asarray(seq.poses, dtype=np.float64)
    intr = seq.intrinsics
    pairs = _pairs(poses, max_pairs)
    needed = sorted({k for p in pairs for k in p} or {0})
    stride = max(1, int(np.ceil(np.sqrt(intr.width * intr.height / POINTS_PER_FRAME))))
    samples, depths, n_valid, n_pix, all_d = {}, {}, 0, 0, []
    for k in needed:
        depth = np.asarray(seq.frame(k).depth_m, dtype=np.float64)
        depths[k] = depth
        n_pix += depth.size
        n_valid += int((depth > 0).sum())
        sub = depth[::stride, ::stride]
        vv, uu = np.nonzero(sub > 0)
        samples[k] = (np.stack([uu * stride, vv * stride], axis=1).astype(np.float64), sub[vv, uu])
        all_d.append(sub[vv, uu])
    d_all = np.concatenate(all_d) if all_d else np.zeros(0)
    valid_fraction = n_valid / max(n_pix, 1)
    median = float(np.median(d_all)) if len(d_all) else None
    pts = []
    for k in needed:
        uv, d = samples[k]
        rays = np.stack([(uv[:, 0] - intr.cx) / intr.fx, (uv[:, 1] - intr.cy) / intr.fy, np.ones(len(d))], axis=1) * d[:, None]
        pts.append(rays @ poses[k, :3, :3].T + poses[k, :3, 3])
    pts_a = np.concatenate(pts) if pts else np.zeros((0, 3))
    extent = float(np.max(np.percentile(pts_a, 98, axis=0) - np.percentile(pts_a, 2, axis=0))) if len(pts_a) > 10 else None
    centres = poses[:, :3, 3]
    spread = float(np.max(centres.max(0) - centres.min(0)))

    usable = [(i, j) for i, j in pairs if len(samples[i][1]) and (depths[j] > 0).any()]
    convs = _conventions(poses, np.asarray(seq.reader.get("T_zup_world", np.eye(4)), dtype=np.float64))

    def score(ci: int, s: float) -> float:
        good = total = 0
        for i, j in usable:
            g, t = _agreement(samples[i], depths[j], convs[ci][i], convs[ci][j], intr, s)
            good, total = good + g, total + t
        return good / total if total else 0.0

    scores = np.array([[score(ci, s) for s in SCALES] for ci in range(len(CONVENTIONS))]) if usable else np.zeros((0, 0))
    baselines = [float(np.linalg.norm(centres[i] - centres[j])) for i, j in usable]
    agreement = best_conv = best_scale = best = None
    observable = False
    if usable:
        agreement = float(scores[0, SCALES.index(1.0)])
        bc, bs = np.unravel_index(int(np.argmax(scores)), scores.shape)
        fine = [SCALES[bs] * 2.0 ** (k / 16) for k in range(-7, 8)]
        fine_scores = [score(int(bc), f) for f in fine]
        k = int(np.argmax(fine_scores))
        best_conv, best_scale, best = int(bc), float(fine[k]), float(fine_scores[k])
        observable = float(scores[0].max() - scores[0].min()) > 0.1

    up_tilt = None
    if check_up and len(poses) >= 3:
        est = estimate_up(poses)
        if not est.ambiguous:
            up_tilt = float(np.degrees(np.arccos(np.clip(est.up[2], -1, 1))))
    problems = _findings(seq, valid_fraction, median, extent, spread, agreement, best_conv, best_scale, best, observable, up_tilt, poses)
    return PlausibilityReport(
        frames_sampled=len(needed), pairs=len(usable), valid_fraction=round(valid_fraction, 4),
        median_depth_m=None if median is None else round(median, 4), scene_extent_m=None if extent is None else round(extent, 3),
        pose_spread_m=round(spread, 3), median_baseline_m=round(float(np.median(baselines)), 3) if baselines else None,
        agreement=None if agreement is None else round(agreement, 3),
        best_convention=None if best_conv is None else CONVENTIONS[best_conv], best_scale=None if best_scale is None else round(best_scale, 4),
        best_agreement=None if best is None else round(best, 3), scale_observable=observable,
        up_tilt_deg=None if up_tilt is None else round(up_tilt, 1), problems=tuple(problems),
    )


def _scale_hint(seq: RGBDSequence, factor: float) -> str:
    scale = seq.reader.get("depth_scale")
    if not scale:
        return f"depth {'smaller' if factor < 1 else 'larger'} by {1 / factor if factor < 1 else factor:.2g}x"
    implied = float(scale) / factor
    known = min(KNOWN_SCALES, key=lambda k: abs(np.log(k / implied)))
    was = f"instead of {float(scale):g} ({seq.reader.get('depth_scale_source', 'the layout')})"
    if abs(np.log(known / implied)) < np.log(1.1):
        return f"depth scale {known:g} ({KNOWN_SCALES[known]}; measured ~{implied:.4g}) {was}"
    return f"depth scale ~{implied:.4g} {was}"


def _findings(seq, valid_fraction, median, extent, spread, agreement, best_conv, best_scale, best, observable, up_tilt, poses) -> list[str]:
    out = []
    if valid_fraction < MIN_VALID_FRACTION:
        out.append(f"depth units or depth files: only {100 * valid_fraction:.1f}% of the sampled depth pixels are valid")
    if median is not None and not DEPTH_RANGE_M[0] <= median <= DEPTH_RANGE_M[1]:
        out.append(f"depth units: median valid depth {median:.3g} m is outside {DEPTH_RANGE_M[0]:g}..{DEPTH_RANGE_M[1]:g} m "
                   f"(depth scale {seq.reader.get('depth_scale', 'n/a')}, from {seq.reader.get('depth_scale_source', 'the layout')})")
    if spread > MAX_SPREAD_M:
        out.append(f"pose units: the camera centres spread over {spread:.4g} m; are the translations in millimetres?")
    if extent is not None and extent > MAX_EXTENT_M:
        out.append(f"depth or pose units: the back-projected points span {extent:.4g} m")
    convention_problem = False
    if agreement is not None and best is not None:
        clearly = best - agreement >= CLEARLY_BETTER and best >= CLEARLY_RATIO * agreement
        measured = f"depth agrees across overlapping views for {100 * agreement:.0f}% of points as read"
        scaled = not SCALE_OK[0] <= best_scale <= SCALE_OK[1]
        if clearly and best_conv != 0:
            convention_problem = True
            extra = f", with {_scale_hint(seq, best_scale)}" if scaled else ""
            out.append(f"pose convention: {measured}, {100 * best:.0f}% if the poses were {CONVENTIONS[best_conv]}{extra} "
                       f"(FunArt reads {seq.reader.get('pose_convention', 'camera-to-world, OpenCV camera')})")
        elif clearly and observable and scaled:
            out.append(f"depth units: {measured}, {100 * best:.0f}% with {_scale_hint(seq, best_scale)}")
        elif best < MIN_AGREEMENT and len(poses) > 1:
            out.append(f"poses or depth: {measured} and at most {100 * best:.0f}% under any pose convention or depth scale tried; "
                       "do the poses belong to these depth images?")
    if (up_tilt is not None and up_tilt > MAX_UP_TILT_DEG and not convention_problem
            and seq.reader.get("up_source") != "estimated from the camera poses"):
        est = estimate_up(poses)
        T = np.asarray(seq.reader.get("T_zup_world", np.eye(4)))
        up_in_layout = T[:3, :3].T @ est.up
        axis = max(("x", "y", "z"), key=lambda a: abs(up_in_layout["xyz".index(a)]))
        sign = "-" if up_in_layout["xyz".index(axis)] < 0 else ""
        out.append(f"up axis: the cameras' horizon is tilted {up_tilt:.0f} deg from the Z-up world made with up = "
                   f"{seq.reader.get('up', 'z')} ({seq.reader.get('up_source', 'the layout')}); the cameras suggest --up {sign}{axis}")
    return out


def require_plausible(seq: RGBDSequence, force: bool = False, where: str | None = None) -> PlausibilityReport:
    """``check_plausibility``; an ImplausibleSequenceError naming the findings unless ``force`` (then a warning)."""
    report = check_plausibility(seq)
    if report.problems:
        name = where or (str(seq.root) if seq.root is not None else "sequence")
        text = f"{name}: implausible RGB-D input: " + " | ".join(report.problems)
        if not force:
            raise ImplausibleSequenceError(text + " (--force fuses it anyway)")
        log.warning("%s (fusing anyway: --force)", text)
    return report
