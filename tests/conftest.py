"""Shared test fixtures. Tests that need ../shared skip cleanly when it is absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("FUNART_SHARED", REPO.parent / "shared"))
PARTNET_DIR = SHARED / "data" / "partnet-mobility"
PARTNET_EXTRA_DIR = SHARED / "data" / "partnet-mobility-extra"


def pytest_collection_modifyitems(config, items):
    if os.environ.get("FUNART_SLOW") == "1":
        return
    skip_slow = pytest.mark.skip(reason="slow test: set FUNART_SLOW=1 to run")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip_slow)


@pytest.fixture(scope="session")
def partnet_dir() -> Path:
    """The shared PartNet-Mobility development objects; skips the test when absent."""
    if not (PARTNET_DIR / "INDEX.tsv").is_file():
        pytest.skip(f"shared PartNet-Mobility data not found at {PARTNET_DIR}")
    return PARTNET_DIR


@pytest.fixture(scope="session")
def partnet_extra_dir() -> Path:
    """The shared extra PartNet-Mobility set (doors, lamps, switches); skips the test when absent."""
    if not (PARTNET_EXTRA_DIR / "INDEX.tsv").is_file():
        pytest.skip(f"shared PartNet-Mobility extra data not found at {PARTNET_EXTRA_DIR}")
    return PARTNET_EXTRA_DIR


class _Terminal:
    """stderr as a terminal: what a progress bar draws, kept (``text()``)."""

    def __init__(self):
        import io

        self._buf = io.StringIO()

    def isatty(self) -> bool:
        return True

    def write(self, text: str) -> int:
        return self._buf.write(text)

    def flush(self) -> None:
        pass

    def text(self) -> str:
        return self._buf.getvalue()


@pytest.fixture
def terminal(monkeypatch) -> _Terminal:
    """Progress drawn on a terminal for the test (bars draw only on one; pytest's capture
    replaces sys.stderr itself, so the bars' stream is replaced, ``funart.progress.stream``)."""
    term = _Terminal()
    monkeypatch.setattr("funart.progress.stream", lambda: term)
    return term
