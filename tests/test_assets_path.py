"""funart.assets_path: the installed funart.assets package first, else the checkout's assets/."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from funart.assets_path import REPO_ASSETS, asset_candidates, asset_path, installed_assets_root
from funart.errors import ConfigError


@pytest.fixture(params=["namespace", "regular"])
def installed(request, tmp_path, monkeypatch):
    """A fake installation laid out like the wheel: <site>/fa_site_pkg/__init__.py and a data-only
    fa_site_pkg/assets/ (no __init__.py, as setup.py ships assets/; "regular": with one), plus a
    separate repo assets/."""
    site = tmp_path / "site"
    (site / "fa_site_pkg" / "assets" / "predictor").mkdir(parents=True)
    (site / "fa_site_pkg" / "__init__.py").write_text("")
    if request.param == "regular":
        (site / "fa_site_pkg" / "assets" / "__init__.py").write_text("")
    (site / "fa_site_pkg" / "assets" / "predictor" / "cpu.safetensors").write_bytes(b"installed")
    (site / "fa_site_pkg" / "assets" / "native_scvae").mkdir()
    repo = tmp_path / "repo_assets"
    (repo / "predictor").mkdir(parents=True)
    (repo / "predictor" / "cpu.safetensors").write_bytes(b"repo")
    (repo / "predictor" / "tiny.safetensors").write_bytes(b"repo-tiny")
    monkeypatch.syspath_prepend(str(site))
    importlib.invalidate_caches()
    yield "fa_site_pkg.assets", site / "fa_site_pkg" / "assets", repo
    for name in ("fa_site_pkg.assets", "fa_site_pkg"):
        sys.modules.pop(name, None)


def test_the_installed_package_wins(installed):
    package, root, repo = installed
    assert installed_assets_root(package) == root
    got = asset_path("predictor/cpu.safetensors", package, repo)
    assert got == root / "predictor" / "cpu.safetensors" and got.read_bytes() == b"installed"
    assert asset_path("native_scvae", package, repo) == root / "native_scvae"
    assert asset_candidates("predictor/cpu.safetensors", package, repo) == [root / "predictor" / "cpu.safetensors", repo / "predictor" / "cpu.safetensors"]


def test_falls_back_to_the_repository_when_the_package_lacks_the_asset(installed):
    package, root, repo = installed
    assert asset_path("predictor/tiny.safetensors", package, repo).read_bytes() == b"repo-tiny"
    # neither has it: the installed location is named (where a "not found" error should point)
    assert asset_path("predictor/paper.safetensors", package, repo) == root / "predictor" / "paper.safetensors"


def test_falls_back_to_the_repository_when_the_package_is_not_installed(tmp_path):
    repo = tmp_path / "assets"
    (repo / "native_scvae").mkdir(parents=True)
    assert installed_assets_root("fa_no_such_pkg.assets") is None
    assert asset_path("native_scvae", "fa_no_such_pkg.assets", repo) == repo / "native_scvae"
    assert asset_path("predictor/cpu.safetensors", "fa_no_such_pkg.assets", repo) == repo / "predictor" / "cpu.safetensors"


@pytest.mark.parametrize("bad", ["", "/etc/passwd", "../secrets", "predictor/../../x"])
def test_rejects_paths_outside_assets(bad):
    with pytest.raises(ConfigError, match="relative path inside assets/"):
        asset_path(bad)


def test_the_checkout_resolves_the_shipped_assets():
    """In this checkout (editable install or none) funart.assets is not importable: the repository wins."""
    if installed_assets_root() is not None:
        pytest.skip("funart.assets is installed as a package here")
    assert asset_path("predictor/cpu.safetensors") == REPO_ASSETS / "predictor" / "cpu.safetensors"
    from funart.commands.predict import default_weights
    from funart.pipeline import DEFAULT_WEIGHTS

    assert DEFAULT_WEIGHTS == default_weights("cpu") == asset_path("predictor/cpu.safetensors")


def _native_dir(env: dict) -> str:
    code = "from funart.backbone import features; print(features.NATIVE_DIR)"
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, timeout=120)
    return run.stdout.strip()


def test_native_dir_env_override_and_default(tmp_path):
    pytest.importorskip("torch")
    env = {k: v for k, v in os.environ.items() if k != "FUNART_NATIVE_SCVAE"}
    assert Path(_native_dir(env)) == asset_path("native_scvae")
    assert Path(_native_dir({**env, "FUNART_NATIVE_SCVAE": str(tmp_path / "mine")})) == tmp_path / "mine"


def test_predict_names_the_missing_default_weights(tmp_path, capsys):
    """No paper-preset weights are shipped: the error names where the resolver looked."""
    from funart.capture.demo import box_room_scene
    from funart.cli import main
    from funart.scene import save_scene

    save_scene(box_room_scene(1), tmp_path / "scene")
    assert main(["predict", str(tmp_path / "scene"), "--out", str(tmp_path / "out"), "--preset", "paper"]) == 2
    err = capsys.readouterr().err
    assert f"predictor weights {asset_path('predictor/paper.safetensors')} not found" in err
    assert not (tmp_path / "out").exists()
