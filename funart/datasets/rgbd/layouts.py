"""The registry of RGB-D folder layouts: detection, ``read_sequence``, the list an unknown folder is told.

A layout is one module with a reader ``read_X(root, options) -> RGBDSequence`` returning poses in
the layout's own world, plus one ``Layout`` entry here (its name, the files that identify it,
the files it needs, its world's up axis). ``read_sequence`` detects the layout (or takes
``options.layout``), reads, and rotates the world so that Z is up (``poses.z_up_transform``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from funart.datasets.rgbd import native, replica, scannet, scannetpp, tum
from funart.datasets.rgbd.options import SequenceOptions
from funart.datasets.rgbd.poses import z_up_transform
from funart.datasets.rgbd.sequence import RGBDSequence
from funart.errors import InputError


@dataclass(frozen=True)
class Layout:
    """One accepted folder layout.

    detect: whether a folder looks like this layout (cheap: file names only). expects: the files
    it needs, for error messages. world_up: the ``poses.UP_AXES`` name of the axis its world
    has up, or None when the format does not say (estimated from the poses).
    """

    name: str
    title: str
    detect: Callable[[Path], bool]
    read: Callable[[Path, SequenceOptions], RGBDSequence]
    expects: str
    world_up: str | None


def _has(*names: str) -> Callable[[Path], bool]:
    return lambda root: all((root / n).exists() for n in names)


LAYOUTS: dict[str, Layout] = {
    layout.name: layout
    for layout in (
        Layout("funart", "FunArt native", _has(native.SEQUENCE_JSON), native.read_native, "sequence.json + color/ depth/ poses/", "z"),
        Layout("scannet", "ScanNet export (SensReader)", _has("color", "depth", "pose", "intrinsic"), scannet.read_scannet,
               "color/N.jpg, depth/N.png (mm), pose/N.txt, intrinsic/intrinsic_depth.txt + intrinsic_color.txt", scannet.WORLD_UP),
        Layout("scannetpp", "ScanNet++ iPhone", lambda root: (scannetpp.iphone_folder(root) / scannetpp.POSES_JSON).is_file(),
               scannetpp.read_scannetpp, "[iphone/]pose_intrinsic_imu.json, rgb/frame_N.jpg or rgb.mp4, depth/frame_N.png (mm)",
               scannetpp.WORLD_UP),
        Layout("tum", "TUM RGB-D", _has("rgb.txt", "depth.txt"), tum.read_tum,
               "rgb.txt, depth.txt, groundtruth.txt (+ --intrinsics)", tum.WORLD_UP),
        Layout("replica", "Replica / NICE-SLAM", _has("traj.txt", "results"), replica.read_replica,
               "traj.txt, results/frameN.jpg + depthN.png, cam_params.json (here or in the parent)", replica.WORLD_UP),
    )
}
"""Every accepted layout, by the name ``--layout`` takes."""


def accepted_layouts() -> str:
    """One line listing each layout and the files it expects."""
    return "; ".join(f"{lay.name} ({lay.expects})" for lay in LAYOUTS.values())


def detect_layout(path: str | Path) -> str:
    """The name of the layout of folder ``path``; an InputError listing the accepted ones when none fits."""
    root = Path(path)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder (expected an RGB-D sequence folder)")
    found = [lay.name for lay in LAYOUTS.values() if lay.detect(root)]
    if len(found) > 1:
        raise InputError(f"{root}: looks like several layouts ({', '.join(found)}); pass --layout NAME")
    if not found:
        raise InputError(f"{root}: not an RGB-D sequence folder of any accepted layout: {accepted_layouts()}")
    return found[0]


def read_sequence(path: str | Path, options: SequenceOptions | None = None, *, layout: str | None = None) -> RGBDSequence:
    """Open an RGB-D sequence folder of any accepted layout; frames load lazily.

    The layout comes from ``layout``, else ``options.layout``, else detection. The poses come out
    camera-to-world, OpenCV camera, in a Z-up world; ``sequence.reader`` records how the folder
    was read (layout, depth scale, intrinsics source, up axis, frames left out).
    """
    opts = options or SequenceOptions()
    root = Path(path)
    name = layout or opts.layout
    if name is None:
        name = detect_layout(root)
    elif name not in LAYOUTS:
        raise InputError(f"--layout: {name!r} is not one of {', '.join(LAYOUTS)}")
    elif not root.is_dir():
        raise InputError(f"{root}: not a folder (expected an RGB-D sequence folder)")
    lay = LAYOUTS[name]
    seq = lay.read(root, opts)
    T, info = z_up_transform(seq.poses, opts.up, lay.world_up, lay.name)
    info["T_zup_world"] = T.tolist()
    return seq.with_world(T, **info)
