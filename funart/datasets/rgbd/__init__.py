"""Posed RGB-D sequences: the in-memory types, one reader per folder layout, plausibility checks.

``read_sequence(path, options)`` opens a folder of any accepted layout (``LAYOUTS``: FunArt's own
``sequence.json``, a ScanNet export, a ScanNet++ iPhone capture, TUM RGB-D, Replica / NICE-SLAM),
detected from its files or forced with ``SequenceOptions.layout``; every reader yields OpenCV
camera-to-world poses in a Z-up world and depth in metres. ``check_plausibility`` measures a
sequence before fusion and stops on the likely causes of an empty or shrunken map (depth units,
pose convention). ``write_sequence`` writes FunArt's own layout.
"""

from funart.datasets.rgbd.layouts import LAYOUTS, Layout, accepted_layouts, detect_layout, read_sequence
from funart.datasets.rgbd.native import COLOR_FORMATS, DEPTH_FORMATS, FORMAT_NAME, FORMAT_VERSION, POSE_LAYOUTS, write_sequence
from funart.datasets.rgbd.options import NAMED_INTRINSICS, SequenceOptions
from funart.datasets.rgbd.sequence import CameraIntrinsics, RGBDFrame, RGBDSequence

__all__ = [
    "COLOR_FORMATS",
    "DEPTH_FORMATS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "LAYOUTS",
    "NAMED_INTRINSICS",
    "POSE_LAYOUTS",
    "CameraIntrinsics",
    "Layout",
    "RGBDFrame",
    "RGBDSequence",
    "SequenceOptions",
    "accepted_layouts",
    "detect_layout",
    "read_sequence",
    "write_sequence",
]
