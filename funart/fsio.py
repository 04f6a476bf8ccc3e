"""Atomic, deterministic file output: nothing half written, same inputs give the same bytes.

Every write goes through a hidden temp next to its target (``.NAME.funart-XXXXXXXX.tmp``, a file
or a folder; the ``funart-`` tag keeps other programs' temps out of the clean-up) that is renamed
into place when complete. While its writer runs, the temp is locked
(``flock`` on its file descriptor, which the kernel releases when the process ends, SIGKILL
included), so a temp that can be locked is a leftover of a dead writer: ``remove_stale_temps``
removes those (every command that writes calls it for the folders it writes into) and never
touches a temp whose writer is still running. A temp is created under an ``.init`` name and
renamed to ``.tmp`` only once it is locked, so no cleaner can see it unlocked. Replacing a
folder moves the old one to ``.NAME.funart-XXXXXXXX.old`` (locked too) for the instant between the two
renames; a cleaner puts a dead writer's ``.old`` back when the new folder never arrived.
Where the file system has no ``flock`` (some network mounts) temps are left alone.

What may be replaced is decided by ``funart.outputs`` (a folder FunArt did not write never is);
a failed result never replaces a previous good one (it goes to ``NAME.failed`` beside it).
``read_json`` reads a JSON file with one error for a missing file and one for bad JSON.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import re
import secrets
import shutil
import tempfile
import time
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from funart.errors import FunArtError, InputError

if TYPE_CHECKING:
    from funart.manifest import OutputSpec

log = logging.getLogger(__name__)
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)
FAILED_SUFFIX = ".failed"
"""a failed result whose target holds a good one is committed to NAME.failed instead"""
_TEMP_TAG = "funart-"
"""in every temp name: only FunArt's temps are ever cleaned up"""
_INIT_GRACE_S = 60.0
"""an ``.init`` temp (its writer died between creating and locking it) older than this is stale"""

try:
    import fcntl
except ImportError:  # not POSIX: no locks, so no temp is ever judged stale
    fcntl = None


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# ------------------------------------------------------------------------------------------------
# locked temps
# ------------------------------------------------------------------------------------------------
def _lock(fd: int, wait: bool) -> bool | None:
    """flock ``fd``: True when locked, False when another process holds it, None when the file
    system cannot lock."""
    if fcntl is None:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        return True
    except BlockingIOError:
        return False
    except OSError:
        return None


def _open_locked(path: Path) -> int:
    """An fd on ``path`` (file or folder) holding its lock (or none where locks are unsupported)."""
    fd = os.open(path, os.O_RDONLY)
    _lock(fd, wait=True)
    return fd


def _promote(init: Path) -> Path:
    """Rename a locked ``.init`` temp to its ``.tmp`` name, the one cleaners look at."""
    tmp = init.with_name(init.name[: -len(".init")] + ".tmp")
    os.rename(init, tmp)
    return tmp


def _temp_prefix(path: Path) -> str:
    return f".{path.name}.{_TEMP_TAG}"


def _temp_pattern(name: str | None) -> re.Pattern:
    # tempfile's names: the prefix, 8 characters of [a-z0-9_], the suffix
    stem = re.escape(name) if name is not None else r".+"
    return re.compile(rf"\.(?P<name>{stem})\.{_TEMP_TAG}[a-z0-9_]{{8}}\.(?P<kind>tmp|init|old)")


def remove_stale_temps(folder: str | os.PathLike, name: str | None = None) -> list[Path]:
    """Remove what atomic writes into ``folder`` left behind when their process died: temps whose
    writer is dead (their lock is free), and a dead commit's ``.old`` folder (removed when the new
    output is in place, else moved back to its name). ``name``: only the temps of that output.
    Returns the paths removed or restored. Temps of running writers are never touched."""
    folder = Path(folder)
    try:
        entries = sorted(folder.iterdir())
    except OSError:
        return []
    pattern = _temp_pattern(name)
    done = []
    for stale in entries:
        m = pattern.fullmatch(stale.name)
        if m is None or stale.is_symlink():
            continue
        try:
            fd = os.open(stale, os.O_RDONLY)
        except OSError:
            continue
        try:
            if _lock(fd, wait=False) is not True:
                continue  # its writer is alive (or the file system cannot tell)
            if m["kind"] == "init" and time.time() - os.fstat(fd).st_mtime < _INIT_GRACE_S:
                continue
            target = folder / m["name"]
            if m["kind"] == "old" and not target.exists():
                os.rename(stale, target)  # the commit died between its two renames: restore
                log.warning("restored %s from %s (an interrupted commit)", target, stale.name)
            elif stale.is_dir():
                shutil.rmtree(stale, ignore_errors=True)
            else:
                with contextlib.suppress(FileNotFoundError):
                    stale.unlink()
            done.append(stale)
        finally:
            os.close(fd)
    return done


def remove_partial_outputs(path: str | os.PathLike) -> list[Path]:
    """``remove_stale_temps`` for the temps of one output ``path`` (files or folders)."""
    path = Path(path)
    return remove_stale_temps(path.parent, path.name)


# ------------------------------------------------------------------------------------------------
# files
# ------------------------------------------------------------------------------------------------
def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a locked temp file in the same folder and an atomic rename.

    The file gets the permissions a plain ``open(path, "w")`` would give (0o666 minus the umask),
    not mkstemp's private 0o600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, init = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=".init", dir=path.parent)
    tmp = None
    try:
        _lock(fd, wait=True)
        tmp = _promote(Path(init))
        with os.fdopen(fd, "wb", closefd=False) as fh:
            fh.write(data)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp or init)
        raise
    finally:
        os.close(fd)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


# ------------------------------------------------------------------------------------------------
# folders
# ------------------------------------------------------------------------------------------------
# temp folders of the atomic_output_dir blocks now open in this process -> (status, error)
_OPEN: dict[str, tuple[str, str | None]] = {}
# temp folder -> where its block committed it (the target, or NAME.failed beside it)
_COMMITTED: dict[str, Path] = {}


@contextlib.contextmanager
def atomic_output_dir(path: str | os.PathLike, spec: OutputSpec | None = None) -> Iterator[Path]:
    """Yield a fresh temp folder next to ``path``; on success it replaces ``path`` whole.

    On any exception the temp folder is removed and ``path`` is left as it was, so an
    interrupted run never leaves a half-written result that looks complete. The last file
    written before the rename is the output manifest (``funart.manifest``; ``spec``, else the
    current ``output_context``), so a folder with a manifest was committed whole. A folder
    committed inside another one's temp folder is part of that output and gets no manifest.

    ``path`` must be absent, an empty folder or a FunArt output (``funart.outputs.check_replaceable``;
    OutputError otherwise, before anything is written). A block marked failed
    (``set_output_status``) whose ``path`` holds a good result is committed to
    ``NAME.failed`` beside it instead; ``committed_path(tmp)`` says where it went.
    """
    from funart.manifest import current_spec, manifest_for, write_manifest
    from funart.outputs import check_replaceable, keeps_good_result

    path = Path(path)
    nested = any(os.path.abspath(path).startswith(open_tmp + os.sep) for open_tmp in _OPEN)
    if not nested:
        remove_stale_temps(path.parent)
        check_replaceable(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    init = Path(tempfile.mkdtemp(prefix=_temp_prefix(path), suffix=".init", dir=path.parent))
    fd = _open_locked(init)
    try:
        tmp = _promote(init)
    except BaseException:
        os.close(fd)
        shutil.rmtree(init, ignore_errors=True)
        raise
    key = os.path.abspath(tmp)
    _OPEN[key] = ("ok", None)
    try:
        try:
            yield tmp
            status, error = _OPEN[key]
            if not nested:
                write_manifest(tmp, manifest_for(spec or current_spec(), status, error))
            os.chmod(tmp, 0o777 & ~_umask())  # a plain mkdir's permissions, not mkdtemp's private 0o700
            target = path
            if not nested:
                check_replaceable(path)  # again: something may have appeared there meanwhile
                if status == "failed" and keeps_good_result(path):
                    target = path.with_name(path.name + FAILED_SUFFIX)
                    check_replaceable(target)
            _replace_dir(tmp, target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        finally:
            _OPEN.pop(key, None)
    finally:
        os.close(fd)
    _COMMITTED[key] = target


def committed_path(tmp: str | os.PathLike) -> Path:
    """Where the ``atomic_output_dir`` block whose temp folder was ``tmp`` committed its output."""
    key = os.path.abspath(tmp)
    if key not in _COMMITTED:
        raise ValueError(f"{tmp} is not the temp folder of a committed atomic_output_dir block")
    return _COMMITTED[key]


def _replace_dir(tmp: Path, path: Path) -> None:
    """Rename ``tmp`` onto ``path``; an existing ``path`` goes to a locked ``.old`` first and is
    removed after (a cleaner restores it if this process dies between the renames)."""
    if not path.exists() and not path.is_symlink():
        os.replace(tmp, path)
        return
    fd = _open_locked(path)
    try:
        old = path.with_name(f"{_temp_prefix(path)}{secrets.token_hex(4)}.old")
        os.replace(path, old)
        os.replace(tmp, path)
        shutil.rmtree(old, ignore_errors=True)
    finally:
        os.close(fd)


def set_output_status(tmp: str | os.PathLike, status: str, error: str | None = None) -> None:
    """Record in the manifest of the open ``atomic_output_dir`` block whose temp folder is
    ``tmp`` that the command ran to its end but failed (``status="failed"``, with ``error``)."""
    key = os.path.abspath(tmp)
    if key not in _OPEN:
        raise ValueError(f"{tmp} is not the temp folder of an open atomic_output_dir block")
    _OPEN[key] = (status, error)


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


def read_json(path: Path, what: str, error: type[FunArtError] = InputError) -> Any:
    """The parsed JSON file ``path`` (UTF-8, a leading byte-order mark allowed); ``error``
    (InputError for users' files, ConfigError for parameter files) naming the file, and ``what``
    it holds when it is missing."""
    if not path.is_file():
        raise error(f"{path}: missing ({what})")
    try:
        return json.loads(path.read_text(encoding="utf-8-sig"))
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid JSON ({exc})") from exc


def read_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
