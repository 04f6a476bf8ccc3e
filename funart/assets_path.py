"""Where the shipped assets (native SC-VAE, predictor weights) are, installed or in a checkout.

``setup.py`` installs the repository's ``assets/`` folder as the ``funart.assets`` package data,
so a wheel install finds them under ``site-packages/funart/assets/``; an editable install or a
plain checkout finds them in the repository's ``assets/``. One resolver for both::

    asset_path("predictor/cpu.safetensors")   # a file
    asset_path("native_scvae")                # a folder

Only the standard library is imported (the CLI imports this at startup).
"""

from __future__ import annotations

import importlib.util
import logging
import os
from importlib import resources
from pathlib import Path, PurePosixPath

from funart.errors import ConfigError

log = logging.getLogger(__name__)

ASSETS_PACKAGE = "funart.assets"
REPO_ASSETS = Path(__file__).resolve().parents[1] / "assets"


def installed_assets_root(package: str = ASSETS_PACKAGE) -> Path | None:
    """The folder of the installed ``package`` (funart.assets) on disk, or None when not installed.

    None also when the package lives somewhere that is not a plain folder (a zip import), since
    the loaders need real file paths.
    """
    try:
        root = resources.files(package)
    except (ImportError, TypeError):  # not installed / not a package
        return None
    try:
        return Path(os.fspath(root))
    except TypeError:  # a namespace package (no __init__.py) over several folders: the first on-disk one
        spec = importlib.util.find_spec(package)
        for loc in (spec.submodule_search_locations or []) if spec else []:
            if Path(loc).is_dir():
                return Path(loc)
        return None


def _check_relative(relative: str) -> PurePosixPath:
    rel = PurePosixPath(relative)
    if not relative or rel.is_absolute() or ".." in rel.parts:
        raise ConfigError(f"asset path {relative!r}: expected a relative path inside assets/ such as 'predictor/cpu.safetensors'")
    return rel


def asset_candidates(relative: str, package: str = ASSETS_PACKAGE, repo_assets: Path = REPO_ASSETS) -> list[Path]:
    """Where ``relative`` may be, in lookup order: the installed ``funart.assets``, then the repository's assets/."""
    rel = _check_relative(relative)
    out = []
    root = installed_assets_root(package)
    if root is not None:
        out.append(root.joinpath(*rel.parts))
    repo = Path(repo_assets).joinpath(*rel.parts)
    if repo not in out:
        out.append(repo)
    return out


def asset_path(relative: str, package: str = ASSETS_PACKAGE, repo_assets: Path = REPO_ASSETS) -> Path:
    """Path of the shipped asset ``relative`` (a file or a folder, '/'-separated, relative to assets/).

    The installed ``funart.assets`` package wins when it has the asset; otherwise the repository's
    assets/ folder. When neither has it, the first candidate is returned (the installed location
    when the package is installed, else the repository's), so a "not found" error names where it
    was expected. ``package`` / ``repo_assets`` exist for tests.
    """
    candidates = asset_candidates(relative, package, repo_assets)
    for path in candidates:
        if path.exists():
            return path
    log.debug("asset %s not found in %s", relative, [str(p) for p in candidates])
    return candidates[0]
