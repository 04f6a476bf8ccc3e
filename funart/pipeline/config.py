"""``RunConfig``: the settings of ``funart run`` and the one home of the prediction defaults.

The CLI option groups (``funart.cli_options``) read their defaults from these fields, so a
default such as the O-Voxel resolution or the score threshold is written once. Light imports
only: ``funart --help`` builds its parsers from this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from funart.assets_path import asset_path
from funart.errors import ConfigError

DEFAULT_WEIGHTS = asset_path("predictor/cpu.safetensors")
"""the shipped CPU-preset predictor weights (installed funart.assets, else the checkout's assets/)"""


@dataclass(frozen=True)
class RunConfig:
    """Settings of ``funart run`` (lengths in m)."""

    device: str = "auto"
    """"auto" (CUDA when available), "cpu" or "cuda[:i]" for the backbone and the predictor"""
    backbone: str = "native"
    """"native" (the shipped small SC-VAE) or a folder with official TRELLIS.2 checkpoints"""
    weights: str | None = None
    """predictor checkpoint (.safetensors); default: the shipped CPU-preset weights"""
    preset: str | None = None
    """predictor preset the checkpoint must have (default: whatever it declares)"""
    resolution: int = 64
    """O-Voxel resolution R (the paper uses 512; the native backbone is trained at 64)"""
    voxel_size_m: float = 0.01
    """TSDF voxel size"""
    segmenter: Literal["auto", "masks", "geometric"] = "auto"
    """instance labels from the sequence's 2D masks, the 3D geometric segmenter, or masks when present"""
    min_frames_seen: int = 3
    """objects seen in fewer frames are dropped (recorded in the report)"""
    min_score: float = 0.25
    """predicted parts / FIEs scoring below this are discarded"""
    decoder_only: bool = False
    """use the learned decoder's parts alone (default: merged with the geometric rules' parts,
    ``funart.model.ensemble``)"""
    sim: bool = True
    """run the MuJoCo joint sweeps (off: --no-sim)"""
    repair: bool = False
    """simulation-backed joint repair of the predicted parts (``funart.sim_check.repair``; on:
    --repair); off by default: benchmarks/RESULTS.md, "Repair decision rule and fusion refit, session 4", says why"""
    max_coacd_hulls: int = 16
    cache_dir: str | None = None
    """stage cache; default ``<OUT>.cache`` next to the output folder"""
    progress: bool = True
    layout: str | None = None
    """sequence folder layout (``funart.datasets.rgbd.LAYOUTS``); default: detected from its files"""
    intrinsics: str | None = None
    """intrinsics where the sequence has none (TUM) or to replace its own (``SequenceOptions.intrinsics``)"""
    depth_scale: float | None = None
    """raw depth units per metre of 16-bit depth PNGs; default: the layout's"""
    up: str = "auto"
    """the sequence world's up axis ("auto": the layout's, else estimated from the poses)"""
    max_time_diff_s: float = 0.02
    """timestamped layouts (TUM): the most associated colour / depth / pose samples may differ in time"""
    force: bool = False
    """fuse a sequence that fails the plausibility checks (``funart.datasets.rgbd.plausibility``)"""
    ground_truth: str | None = None
    """a ground-truth scene folder to score the result against (``funart demo`` passes its own
    scene): report.json ``scorecard``, ``funart.pipeline.scorecard``"""

    def sequence_options(self):
        from funart.datasets.rgbd import SequenceOptions

        return SequenceOptions(layout=self.layout, intrinsics=self.intrinsics, depth_scale=self.depth_scale, up=self.up,
                               max_time_diff_s=self.max_time_diff_s)

    def __post_init__(self) -> None:
        if self.segmenter not in ("auto", "masks", "geometric"):
            raise ConfigError(f"RunConfig.segmenter: {self.segmenter!r}, expected auto, masks or geometric")
        if not isinstance(self.resolution, int) or self.resolution < 16 or self.resolution & (self.resolution - 1):
            raise ConfigError(f"RunConfig.resolution: expected a power of two >= 16, got {self.resolution!r}")
        if not (0 < self.voxel_size_m <= 0.1):
            raise ConfigError(f"RunConfig.voxel_size_m: expected (0, 0.1] m, got {self.voxel_size_m!r}")
        self.sequence_options()  # bad --up / --depth-scale fail before any work
