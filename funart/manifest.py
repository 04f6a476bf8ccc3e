"""The output manifest: ``funart_output.json`` says a folder is a complete FunArt output, and of what.

``funart.fsio.atomic_output_dir`` writes it as the last file before the temp folder is renamed
into place, so a folder whose manifest reads back was committed whole. It records the command
that made the folder, the inputs it read (with fingerprints taken when the work started), the
configuration, the FunArt version and git commit, and whether the command succeeded.

Two readers rely on it: ``funart batch --resume`` (an item is done when its output's manifest
says ``ok`` for the same command, configuration and unchanged inputs: ``up_to_date``), and the
guard against overwriting a user's own folder (``read_manifest`` returns None for a folder
FunArt did not write, and raises ``ManifestError`` for one whose manifest is damaged).

What a command writes is described by an ``OutputSpec``, taken from the innermost
``output_context`` (``funart.cli`` opens one per command from its arguments, batch workers one
per item); without one the command is recorded as ``api``. The ``created`` time makes the
manifest the one file of an output that differs between two otherwise identical runs.
"""

from __future__ import annotations

import argparse
import contextlib
import contextvars
import functools
import hashlib
import json
import os
import subprocess
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from funart.errors import InputError, listed, shown

MANIFEST_NAME = "funart_output.json"
SCHEMA = "funart.output"
VERSION = 1
STATUSES = ("ok", "failed")


class ManifestError(InputError):
    """A ``funart_output.json`` that exists but cannot be read as a manifest."""


@dataclass(frozen=True)
class InputRecord:
    """One input path as it was when the work started."""

    path: str
    """absolute path"""
    kind: str
    """file | dir | missing"""
    files: int
    bytes: int
    fingerprint: str
    """``stat-sha256:`` + hash of every file's relative path, size and mtime (cheap on big sequences)"""


@dataclass(frozen=True)
class OutputSpec:
    """What a command is about to write: its name, the inputs it reads and its settings."""

    command: str
    inputs: tuple[InputRecord, ...] = ()
    config: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class OutputManifest:
    """The parsed ``funart_output.json``."""

    command: str
    status: str
    """ok | failed (the command ran to its end but reported a failure)"""
    inputs: tuple[InputRecord, ...]
    config: dict
    created: str
    """ISO 8601, UTC"""
    funart_version: str
    git_sha: str | None
    error: str | None = None


def fingerprint(path: str | os.PathLike) -> InputRecord:
    """Record ``path`` (file or folder) by the stat of every file under it, without reading data."""
    p = Path(path).absolute()
    h = hashlib.sha256()
    if p.is_file():
        st = p.stat()
        h.update(f"{st.st_size}:{st.st_mtime_ns}".encode())
        return InputRecord(str(p), "file", 1, st.st_size, f"stat-sha256:{h.hexdigest()[:32]}")
    if not p.is_dir():
        return InputRecord(str(p), "missing", 0, 0, "missing")
    n = size = 0
    for f in sorted(q for q in p.rglob("*") if q.is_file()):
        st = f.stat()
        n, size = n + 1, size + st.st_size
        h.update(f"{f.relative_to(p).as_posix()}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return InputRecord(str(p), "dir", n, size, f"stat-sha256:{h.hexdigest()[:32]}")


def make_spec(command: str, inputs: Sequence[str | os.PathLike] = (), config: Mapping[str, Any] | None = None) -> OutputSpec:
    """An ``OutputSpec`` with ``inputs`` fingerprinted now and ``config`` made JSON-plain."""
    return OutputSpec(command, tuple(fingerprint(p) for p in inputs), _plain(config or {}))


_CURRENT: contextvars.ContextVar[OutputSpec | None] = contextvars.ContextVar("funart_output_spec", default=None)


@contextlib.contextmanager
def output_context(spec: OutputSpec) -> Iterator[OutputSpec]:
    """Outputs committed inside this block record ``spec`` in their manifest."""
    token = _CURRENT.set(spec)
    try:
        yield spec
    finally:
        _CURRENT.reset(token)


def current_spec() -> OutputSpec:
    return _CURRENT.get() or OutputSpec("api")


def cli_spec(parser: argparse.ArgumentParser, argv: Sequence[str], args: argparse.Namespace) -> OutputSpec:
    """The spec of one ``funart`` invocation: the subcommand path (``batch run``), every parsed
    argument that is an existing path as an input, the others but the outputs (``funart.outputs``)
    and ``--overwrite`` as config."""
    from funart.outputs import output_dests

    skip = {"command", "verbose", "out", "overwrite", *output_dests(args)}
    words, action_parser = [], parser
    for token in argv:
        sub = next((a for a in action_parser._actions if isinstance(a, argparse._SubParsersAction)), None)
        if sub is None:
            break
        if token in sub.choices:
            words.append(token)
            action_parser = sub.choices[token]
    inputs, config = [], {}
    for key, value in sorted(vars(args).items()):
        if key.startswith("_") or key in skip:
            continue
        paths = value if isinstance(value, list) and value and all(isinstance(v, Path) for v in value) else [value]
        if all(isinstance(v, Path) and v.exists() for v in paths):
            inputs.extend(paths)
        else:
            config[key] = value
    return make_spec(" ".join(words) or "funart", inputs, config)


def manifest_for(spec: OutputSpec, status: str = "ok", error: str | None = None) -> OutputManifest:
    if status not in STATUSES:
        raise ValueError(f"manifest status {status!r}, expected one of {listed(STATUSES)}")
    from funart import __version__

    created = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return OutputManifest(spec.command, status, spec.inputs, dict(spec.config), created, __version__, git_sha(), error)


def manifest_json(manifest: OutputManifest) -> str:
    return json.dumps({"schema": SCHEMA, "version": VERSION, **asdict(manifest)}, indent=1, sort_keys=True) + "\n"


def write_manifest(folder: str | os.PathLike, manifest: OutputManifest) -> Path:
    """Write (atomically) the manifest of an existing folder; returns its path."""
    from funart.fsio import atomic_write_text

    path = Path(folder) / MANIFEST_NAME
    atomic_write_text(path, manifest_json(manifest))
    return path


def read_manifest(folder: str | os.PathLike) -> OutputManifest | None:
    """The folder's manifest; None when it has none (not a FunArt output, or not committed).

    Raises ManifestError naming the file and field when the manifest exists but is malformed.
    """
    path = Path(folder) / MANIFEST_NAME
    if not path.is_file():
        return None
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ManifestError(f"{path}: not a readable JSON manifest ({exc.__class__.__name__}: {exc})") from None
    if not isinstance(raw, dict):
        raise ManifestError(f"{path}: expected a JSON object, got {type(raw).__name__}")
    if raw.get("schema") != SCHEMA or raw.get("version") != VERSION:
        raise ManifestError(f"{path}: schema/version {shown(raw.get('schema'))}/{shown(raw.get('version'))}, expected {shown(SCHEMA)}/{VERSION}")
    _expect(path, raw, "command", str)
    _expect(path, raw, "created", str)
    _expect(path, raw, "funart_version", str)
    _expect(path, raw, "config", dict)
    _expect(path, raw, "inputs", list)
    _expect(path, raw, "git_sha", (str, type(None)))
    _expect(path, raw, "error", (str, type(None)))
    if raw.get("status") not in STATUSES:
        raise ManifestError(f"{path}: status {shown(raw.get('status'))}, expected one of {listed(STATUSES)}")
    inputs = []
    for i, rec in enumerate(raw["inputs"]):
        try:
            inputs.append(InputRecord(str(rec["path"]), str(rec["kind"]), int(rec["files"]), int(rec["bytes"]), str(rec["fingerprint"])))
        except (TypeError, KeyError, ValueError):
            raise ManifestError(f"{path}: inputs[{i}]: expected path, kind, files, bytes and fingerprint") from None
    return OutputManifest(raw["command"], raw["status"], tuple(inputs), raw["config"], raw["created"], raw["funart_version"], raw["git_sha"], raw["error"])


def up_to_date(folder: str | os.PathLike, spec: OutputSpec) -> tuple[bool, str]:
    """(True, why) when ``folder`` is a successful output of ``spec`` whose inputs have not
    changed since; otherwise (False, the first reason it is not). Never decided from the
    folder's existence alone."""
    try:
        m = read_manifest(folder)
    except ManifestError as exc:
        return False, str(exc)
    if m is None:
        return False, "no manifest" if Path(folder).exists() else "no output"
    if m.status != "ok":
        return False, f"previous run {m.status}" + (f": {m.error}" if m.error else "")
    if m.command != spec.command:
        return False, f"written by {m.command!r}, not {spec.command!r}"
    if m.config != _plain(spec.config):
        changed = sorted(k for k in set(m.config) | set(spec.config) if m.config.get(k) != _plain(spec.config).get(k))
        return False, f"configuration changed: {', '.join(changed)}"
    before = {r.path: r for r in m.inputs}
    for rec in spec.inputs:
        old = before.get(rec.path)
        if old is None:
            return False, f"input {rec.path} was not an input of that run"
        if old.fingerprint != rec.fingerprint:
            return False, f"input {rec.path} changed since"
    return True, f"done {m.created}"


@functools.lru_cache(maxsize=1)
def git_sha() -> str | None:
    """The commit of the FunArt source checkout this package runs from; None outside a git checkout."""
    src = Path(__file__).resolve().parents[1]
    if not (src / ".git").exists():
        return None
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=src, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def _expect(path: Path, raw: dict, key: str, kind) -> None:
    if not isinstance(raw.get(key), kind):
        raise ManifestError(f"{path}: field {key} is {shown(raw.get(key))}")


def _plain(value: Any) -> Any:
    """JSON round trip (paths and tuples become strings and lists), so specs compare with manifests."""
    return json.loads(json.dumps(value, sort_keys=True, default=str))
