"""Atomic, deterministic file output: nothing half written, same inputs give the same bytes."""

from __future__ import annotations

import contextlib
import io
import os
import re
import shutil
import tempfile
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from funart.manifest import OutputSpec

_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temp file in the same folder and an atomic rename.

    The file gets the permissions a plain ``open(path, "w")`` would give (0o666 minus the umask),
    not mkstemp's private 0o600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


# temp folders of the atomic_output_dir blocks now open in this process -> (status, error)
_OPEN: dict[str, tuple[str, str | None]] = {}


@contextlib.contextmanager
def atomic_output_dir(path: str | os.PathLike, spec: OutputSpec | None = None) -> Iterator[Path]:
    """Yield a fresh temp folder next to ``path``; on success it replaces ``path`` whole.

    On any exception the temp folder is removed and ``path`` is left as it was, so an
    interrupted run never leaves a half-written result that looks complete. The last file
    written before the rename is the output manifest (``funart.manifest``; ``spec``, else the
    current ``output_context``), so a folder with a manifest was committed whole. A folder
    committed inside another one's temp folder is part of that output and gets no manifest.
    """
    from funart.manifest import current_spec, manifest_for, write_manifest

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    key = os.path.abspath(tmp)
    nested = any(key.startswith(open_tmp + os.sep) for open_tmp in _OPEN)
    _OPEN[key] = ("ok", None)
    try:
        yield tmp
        if not nested:
            write_manifest(tmp, manifest_for(spec or current_spec(), *_OPEN[key]))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        _OPEN.pop(key, None)
    os.chmod(tmp, 0o777 & ~_umask())  # a plain mkdir's permissions, not mkdtemp's private 0o700
    old = None
    if path.exists():
        old = path.with_name(f".{path.name}.old-{os.getpid()}")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(path, old)
    os.replace(tmp, path)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def set_output_status(tmp: str | os.PathLike, status: str, error: str | None = None) -> None:
    """Record in the manifest of the open ``atomic_output_dir`` block whose temp folder is
    ``tmp`` that the command ran to its end but failed (``status="failed"``, with ``error``)."""
    key = os.path.abspath(tmp)
    if key not in _OPEN:
        raise ValueError(f"{tmp} is not the temp folder of an open atomic_output_dir block")
    _OPEN[key] = (status, error)


def remove_partial_outputs(path: str | os.PathLike) -> list[Path]:
    """Remove the temp folders / files that atomic writes of ``path`` left behind when their
    process was killed (``.NAME.*.tmp`` next to it); returns what was removed. Call it only
    when no process is still writing ``path``."""
    path = Path(path)
    if not path.parent.is_dir():
        return []
    # tempfile's names: the prefix, 8 characters of [a-z0-9_], the suffix
    pattern = re.compile(rf"\.{re.escape(path.name)}\.[a-z0-9_]{{8}}\.tmp")
    removed = []
    for stale in sorted(p for p in path.parent.iterdir() if pattern.fullmatch(p.name)):
        if stale.is_dir() and not stale.is_symlink():
            shutil.rmtree(stale, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                stale.unlink()
        removed.append(stale)
    return removed


def npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """A .npz archive (readable by np.load) with fixed timestamps and sorted keys: deterministic."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key in sorted(arrays):
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            arr_buf = io.BytesIO()
            np.lib.format.write_array(arr_buf, np.ascontiguousarray(arrays[key]), allow_pickle=False)
            zf.writestr(info, arr_buf.getvalue())
    return buf.getvalue()


def write_npz(path: str | os.PathLike, arrays: Mapping[str, np.ndarray]) -> None:
    atomic_write_bytes(path, npz_bytes(arrays))


def read_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
