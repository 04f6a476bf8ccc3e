"""Where a command may write, decided before it does any work: outputs never destroy data.

Every command that writes declares its output options with ``add_output`` (which also adds
``--overwrite``); ``funart.cli`` runs ``check_outputs`` on them before the command starts:

- an output equal to or inside one of the command's inputs, or holding an input, is refused
  (``funart map SEQ --out SEQ`` would replace the sequence by its map);
- a folder output must be absent, empty, or a FunArt output (``funart_output.json``) of the same
  command; one of another command (or with a damaged manifest) needs ``--overwrite``; a folder
  or file FunArt did not write is never replaced, not even with ``--overwrite``;
- a file output (``plan --json``) that exists needs ``--overwrite``; one inside an input folder
  that exists is never replaced;
- the path must be creatable (its nearest existing ancestor a folder this process can write in:
  tried, not guessed from permission bits), with names short enough for FunArt's temps;
- temps that dead writers left next to it are removed (``fsio.remove_stale_temps``).

``fsio.atomic_output_dir`` applies ``check_replaceable`` again at its start and its commit (for
callers of the Python API and for anything that appeared meanwhile), and commits a failed
result beside a good one (``keeps_good_result``) instead of over it. Light imports only.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from funart.errors import OutputError

MANIFEST_NAME = "funart_output.json"
"""funart.manifest.MANIFEST_NAME (repeated so that building the parsers imports nothing more)"""
MAX_NAME_BYTES = 200
"""the longest output name: FunArt's temps and ``.failed`` add up to 30 bytes to it, and most
file systems allow 255"""
OVERWRITE_HELP = ("replace an existing output of another FunArt command (or a damaged one), or an existing output file; "
                  "never a folder FunArt did not write")

Kind = Literal["dir", "file", "parent", "collection", "work"]


@dataclass(frozen=True)
class OutputArg:
    """One output option of a command: its argparse dest, its flag and what it names."""

    dest: str
    flag: str
    kind: Kind
    """dir: a folder replaced whole; file: a file; parent: a folder holding the ``children``
    outputs; collection: a folder that gets one output folder per item (``funart assets
    generate``; each item is checked when it is written); work: a folder a command resumes in
    (checkpoints, caches), never replaced"""
    children: tuple[str, ...] = ()


def add_output(p: argparse.ArgumentParser, *flags: str, kind: Kind = "dir", children: Sequence[str] = (), **kwargs) -> None:
    """``p.add_argument(*flags, type=output_path, **kwargs)`` for an output path, registered for
    ``check_outputs``, plus ``--overwrite`` (once per parser)."""
    action = p.add_argument(*flags, type=output_path, **kwargs)
    registered = p.get_default("_outputs") or ()
    p.set_defaults(_outputs=(*registered, OutputArg(action.dest, action.option_strings[0] if action.option_strings else action.dest.upper(),
                                                    kind, tuple(children))))
    if kind != "work" and not any("--overwrite" in a.option_strings for a in p._actions):
        p.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)


def output_path(text: str) -> Path:
    """argparse type of an output option: a non-empty path (``Path("")`` would be the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty path")
    return Path(text)


def output_dests(args: argparse.Namespace) -> set[str]:
    """The dests of the output options of the parsed command (they are not inputs)."""
    return {o.dest for o in getattr(args, "_outputs", ())}


def check_outputs(args: argparse.Namespace, command: str, inputs: Iterable[str | os.PathLike]) -> None:
    """Check every output option of the parsed command (module docstring); OutputError on the first bad one."""
    inputs = [Path(i) for i in inputs]
    overwrite = bool(getattr(args, "overwrite", False))
    for out in getattr(args, "_outputs", ()):
        value = getattr(args, out.dest, None)
        if value is None:
            continue
        if out.kind == "file":
            check_output_file(value, inputs, overwrite, out.flag)
        elif out.kind == "parent":
            check_output_parent(value, command, out.children, overwrite, out.flag)
        elif out.kind in ("collection", "work"):
            check_output_folder(value, inputs, out.flag)
        else:
            check_output_dir(value, command, inputs, overwrite, out.flag)


# ------------------------------------------------------------------------------------------------
# the checks
# ------------------------------------------------------------------------------------------------
def check_output_dir(path: str | os.PathLike, command: str, inputs: Sequence[str | os.PathLike] = (), overwrite: bool = False,
                     flag: str = "--out") -> None:
    """A folder output of ``funart COMMAND`` (module docstring)."""
    from funart.fsio import remove_stale_temps
    from funart.manifest import ManifestError, read_manifest

    given, path = _checked_path(path, flag)
    _check_inputs(given, path, inputs, flag, folder=True)
    remove_stale_temps(path.parent)
    if path.is_file():
        raise OutputError(f"{flag} {given} is a file, expected a folder (or a path that does not exist yet)")
    _check_creatable(given, path, flag)
    if not path.is_dir() or not any(path.iterdir()):
        return
    try:
        m = read_manifest(path)
    except ManifestError as exc:
        if overwrite:
            return
        raise OutputError(f"{flag} {given}: its {MANIFEST_NAME} is damaged ({exc}); pass --overwrite to replace the folder") from None
    if m is None:
        raise OutputError(f"{flag} {given} already holds files that FunArt did not write (no {MANIFEST_NAME}); FunArt never replaces "
                          "them, not even with --overwrite: empty it or choose another folder")
    if m.command != command and not overwrite:
        raise OutputError(f"{flag} {given} holds the output of 'funart {m.command}' ({m.created}), not of 'funart {command}': "
                          "pass --overwrite to replace it, or choose another folder")


def check_output_file(path: str | os.PathLike, inputs: Sequence[str | os.PathLike] = (), overwrite: bool = False,
                      flag: str = "--out") -> None:
    """A file output (module docstring)."""
    from funart.fsio import remove_partial_outputs

    given, path = _checked_path(path, flag)
    _check_inputs(given, path, inputs, flag, folder=False)
    if path.is_dir():
        raise OutputError(f"{flag} {given} is a folder, expected a file name")
    if path.exists() and not overwrite:
        raise OutputError(f"{flag} {given} exists: pass --overwrite to replace it, or choose another file")
    _check_creatable(given, path, flag)
    remove_partial_outputs(path)


def check_output_parent(path: str | os.PathLike, command: str, children: Sequence[str], overwrite: bool = False,
                        flag: str = "--out") -> None:
    """A folder a command writes ``children`` outputs into (``funart demo``): each child is a folder output."""
    given, path = _checked_path(path, flag)
    if path.is_file():
        raise OutputError(f"{flag} {given} is a file, expected a folder (or a path that does not exist yet)")
    _check_creatable(given, path, flag)
    for child in children:
        check_output_dir(path / child, command, (), overwrite, f"{flag} {given}: {child}")


def check_output_folder(path: str | os.PathLike, inputs: Sequence[str | os.PathLike] = (), flag: str = "--out") -> None:
    """A folder a command writes into without replacing it (a collection of outputs, a work folder)."""
    given, path = _checked_path(path, flag)
    _check_inputs(given, path, inputs, flag, folder=True)
    if path.is_file():
        raise OutputError(f"{flag} {given} is a file, expected a folder (or a path that does not exist yet)")
    _check_creatable(given, path, flag)
    from funart.fsio import remove_stale_temps

    if path.is_dir():
        remove_stale_temps(path)


def check_replaceable(path: str | os.PathLike) -> None:
    """What ``fsio.atomic_output_dir`` may replace: nothing, an empty folder or a FunArt output folder."""
    path = Path(path)
    if not os.path.lexists(path):
        return
    if path.is_dir():
        if not any(path.iterdir()) or (path / MANIFEST_NAME).is_file():
            return
        raise OutputError(f"{path} holds files that FunArt did not write (no {MANIFEST_NAME}); FunArt never replaces them")
    raise OutputError(f"{path} is a file, not a folder FunArt wrote; FunArt never replaces it")


def adopt_pre_manifest_output(path: str | os.PathLike, own_files: Sequence[str], what: str) -> bool:
    """Give a manifest to a folder that an older FunArt wrote before outputs carried one, so the
    code that writes it can replace it again (resuming a training run from before manifests).

    Adopted only when the folder holds nothing but ``own_files`` and the first of them: a folder
    with any other file stays refused by ``check_replaceable``. Returns True when it adopted.
    """
    import logging

    from funart.manifest import make_spec, manifest_for, write_manifest

    path = Path(path)
    if not path.is_dir() or (path / MANIFEST_NAME).exists():
        return False
    names = {entry.name for entry in path.iterdir()}
    if not names or own_files[0] not in names or not names <= set(own_files):
        return False
    write_manifest(path, manifest_for(make_spec(f"{what} (written before output manifests; adopted)")))
    logging.getLogger(__name__).warning("%s: %s written before output manifests; adopted as a FunArt output", path, what)
    return True


def keeps_good_result(path: str | os.PathLike) -> bool:
    """True when ``path`` is a successful FunArt output (a failed rerun must not replace it)."""
    from funart.manifest import ManifestError, read_manifest

    try:
        m = read_manifest(path)
    except ManifestError:
        return False
    return m is not None and m.status == "ok"


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------
def _checked_path(path: str | os.PathLike, flag: str) -> tuple[str, Path]:
    """(the path as given, the absolute path with symlinks resolved) after the name checks."""
    given = os.fspath(path)
    if "\x00" in given:
        raise OutputError(f"{flag}: the path contains a NUL byte")
    if not given.strip():
        raise OutputError(f"{flag}: empty path")
    resolved = Path(os.path.realpath(given))
    for part in resolved.parts[1:]:
        if len(os.fsencode(part)) > MAX_NAME_BYTES:
            raise OutputError(f"{flag} {given}: the name {part[:40]}... is {len(os.fsencode(part))} bytes long, at most {MAX_NAME_BYTES}")
    return given, resolved


def _check_inputs(given: str, path: Path, inputs: Sequence[str | os.PathLike], flag: str, folder: bool) -> None:
    for inp in inputs:
        src = Path(os.path.realpath(inp))
        if path == src:
            raise OutputError(f"{flag} {given} is the input {inp}: writing there would destroy it; choose another path")
        if src in path.parents and (folder or path.exists()):
            raise OutputError(f"{flag} {given} is inside the input {inp}: writing there would change it; choose a path outside it")
        if folder and path in src.parents:
            raise OutputError(f"{flag} {given} holds the input {inp}: replacing it would destroy the input; choose another folder")


def _check_creatable(given: str, path: Path, flag: str) -> None:
    """The nearest existing ancestor of ``path`` (its parent when it exists) is a folder we can
    create entries in: tried with a temp folder, since permission bits do not tell (root, /proc,
    read-only mounts)."""
    base = path.parent
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise OutputError(f"{flag} {given}: {base} is a file, not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".funart-probe.", dir=base))
    except OSError as exc:
        raise OutputError(f"{flag} {given}: cannot create anything in {base} ({exc.strerror or type(exc).__name__})") from None
