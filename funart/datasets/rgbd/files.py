"""The frame files of a layout folder, named by a number.

Layouts without a frame list (ScanNet, ScanNet++, Replica) identify frames by the number in the
file name (``12.jpg``, ``frame_000012.png``, ``depth000012.png``); ``numbered_files`` lists such
files in numeric order and ``common_frames`` checks that every stream has the same frames,
naming the first ones missing when not (metadata JSON is read by ``funart.fsio.read_json``).
"""

from __future__ import annotations

import re
from pathlib import Path

from funart.errors import InputError


def numbered_files(folder: Path, pattern: str, what: str) -> dict[int, Path]:
    """Files of ``folder`` whose name fully matches ``pattern`` (one group: the frame number), by number."""
    if not folder.is_dir():
        raise InputError(f"{folder}: missing folder of {what}")
    rx = re.compile(pattern)
    out: dict[int, Path] = {}
    for p in folder.iterdir():
        m = rx.fullmatch(p.name)
        if m and p.is_file():
            n = int(m.group(1))
            if n in out:
                raise InputError(f"{folder}: two {what} files for frame {n}: {out[n].name} and {p.name}")
            out[n] = p
    if not out:
        raise InputError(f"{folder}: no {what} files (expected names like {_example(pattern)})")
    return dict(sorted(out.items()))


def common_frames(streams: dict[str, dict[int, Path]], root: Path) -> list[int]:
    """The frame numbers every stream has; an InputError naming what is missing where if they differ."""
    sets = {k: set(v) for k, v in streams.items()}
    union = set().union(*sets.values())
    for name, have in sets.items():
        missing = sorted(union - have)
        if missing:
            counts = ", ".join(f"{k} {len(v)}" for k, v in sets.items())
            raise InputError(
                f"{root}: mismatched frame counts ({counts}): {name} lacks frame{'s' if len(missing) > 1 else ''} "
                f"{', '.join(map(str, missing[:5]))}{' ...' if len(missing) > 5 else ''}"
            )
    return sorted(union)


def _example(pattern: str) -> str:
    return re.sub(r"\(.*?\)", "0", pattern).replace("\\", "")
