"""Where a result came from: the git commit of the checkout (the one helper every benchmark,
training run and fit records)."""

from __future__ import annotations

import subprocess
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[1]
"""the source checkout holding the funart package (not a git tree for an installed wheel)"""


def _git(*args: str, cwd: Path | None = None) -> str | None:
    try:
        return subprocess.run(["git", *args], cwd=cwd or CHECKOUT, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def git_sha(short: bool = True, cwd: Path | None = None) -> str:
    """The commit of the checkout (short or full); "unknown" outside git."""
    return _git("rev-parse", *(["--short"] if short else []), "HEAD", cwd=cwd) or "unknown"


def git_dirty(cwd: Path | None = None) -> bool | None:
    """Whether tracked files differ from the commit; None outside git."""
    out = _git("status", "--porcelain", "--untracked-files=no", cwd=cwd)
    return None if out is None else bool(out)
