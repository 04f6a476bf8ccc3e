"""The viewer in a real headless browser (Debian's chromium, driven by Playwright)."""

from __future__ import annotations

import io
import shutil

import numpy as np
import pytest
import trimesh

from funart.errors import InputError
from funart.scene import ArticulatedObject, FunctionalElement, Joint, Part, Room, SceneGraph, save_scene
from funart.viewer import ViewerServer
from _helpers import box_at

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture()
def out_dir(tmp_path):
    door = Part(
        "door0",
        "door",
        Joint("revolute", (0, 0, 1), (-0.3, -0.31, 0.0), 0.0, 1.7),
        mesh=box_at((0.6, 0.02, 0.8), (0.0, -0.31, 0.45)),
        fies=[FunctionalElement("door0_handle", "handle", T_obj_fie=trimesh.transformations.translation_matrix((0.25, -0.34, 0.45)))],
        free_range=(0.0, 1.2),
    )
    drawer = Part("drawer0", "drawer", Joint("prismatic", (0, -1, 0), (0, -0.3, 0.9), 0.0, 0.4), mesh=box_at((0.5, 0.5, 0.12), (0, 0.0, 0.95)),
                  extras={"sim_check": {"confidence": 0.2, "flags": ["blocked_near_rest"]}})
    cab = ArticulatedObject(
        "cab0", "base_cabinet", base_mesh=box_at((0.6, 0.6, 0.05), (0, 0, 0.025)), parts=[door, drawer],
        T_world_obj=trimesh.transformations.translation_matrix((1.0, 1.0, 0.0)),
    )
    save_scene(SceneGraph("viewer_test", [cab], room=Room(3.0, 3.0)), tmp_path / "out")
    return tmp_path / "out"


def test_server_serves_scene_and_refuses_traversal(out_dir):
    import urllib.error
    import urllib.request

    with ViewerServer(out_dir) as server:
        body = urllib.request.urlopen(server.url + "data/scene_graph.json").read()
        assert b'"viewer_test"' in body
        assert b"importmap" in urllib.request.urlopen(server.url).read()
        assert urllib.request.urlopen(server.url + "static/vendor/three.module.js").status == 200
        with pytest.raises(urllib.error.HTTPError):
            urllib.request.urlopen(server.url + "data/../../../etc/passwd")


def test_missing_scene_graph_is_a_clear_error(tmp_path):
    with pytest.raises(InputError, match="no scene_graph.json"):
        ViewerServer(tmp_path)


@pytest.mark.skipif(CHROMIUM is None, reason="Debian chromium not installed (scripts/setup.sh installs it)")
def test_page_lists_objects_and_slider_moves_part(out_dir):
    from PIL import Image
    from playwright.sync_api import sync_playwright

    with ViewerServer(out_dir) as server, sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=CHROMIUM,
            args=["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"],
        )
        page = browser.new_page(viewport={"width": 900, "height": 600})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(server.url)
        page.wait_for_function("window.funartViewer && (window.funartViewer.ready || window.funartViewer.error)", timeout=30000)
        assert page.evaluate("window.funartViewer.error") is None, errors
        assert "cab0" in page.inner_text("#objects") and "door0" in page.inner_text("#objects")
        assert page.inner_text("#verdict-cab0-door0") == "not checked"  # no sweep record: never shown as verified
        assert page.inner_text("#verdict-cab0-drawer0") == "flagged (blocked_near_rest)"
        assert "0 verified, 1 flagged, 1 not checked" in page.inner_text("#summary")
        before = np.asarray(Image.open(io.BytesIO(page.locator("canvas").screenshot())).convert("RGB"), dtype=np.int16)
        slider = page.locator("#slider-cab0-door0")
        slider.evaluate("(el) => { el.value = 1.5; el.dispatchEvent(new Event('input')); }")
        after = np.asarray(Image.open(io.BytesIO(page.locator("canvas").screenshot())).convert("RGB"), dtype=np.int16)
        changed = (np.abs(after - before).sum(-1) > 30).mean()
        assert changed > 0.01, f"only {changed:.4f} of the pixels changed when the door opened"
        # 1.5 rad is past the collision-free range (1.2): the page says so and paints the part red
        assert "collides" in page.inner_text("#info-cab0-door0")
        red = ((after[..., 0] > 200) & (after[..., 1] < 60) & (after[..., 2] < 60)).mean()
        assert red > 0.002
        browser.close()
        assert not errors


def _get(url: str, host: str | None = None) -> int:
    import urllib.error
    import urllib.request

    req = urllib.request.Request(url, headers={"Host": host} if host else {})
    try:
        return urllib.request.urlopen(req).status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_server_refuses_foreign_host_headers_and_lists_no_folders(out_dir):
    (out_dir / "sub").mkdir()
    (out_dir / "sub" / "private.txt").write_text("x")
    with ViewerServer(out_dir) as server:
        port = server.httpd.server_address[1]
        assert _get(server.url + "data/scene_graph.json") == 200
        assert _get(server.url + "data/scene_graph.json", host=f"localhost:{port}") == 200
        assert _get(server.url + "data/scene_graph.json", host=f"evil.example:{port}") == 421  # DNS rebinding
        assert _get(server.url + "data/scene_graph.json", host="127.0.0.1:1") == 421
        assert _get(server.url + "data/sub/") == 404 and _get(server.url + "data/") == 404
        assert _get(server.url + "data/sub/private.txt") == 200


def test_server_validates_the_scene_it_serves(out_dir):
    import json

    from funart.errors import SceneFormatError

    path = out_dir / "scene_graph.json"
    text = path.read_text()
    data = json.loads(text)

    def zero_axis(node):
        if isinstance(node, dict):
            if "axis" in node:
                node["axis"] = [0, 0, 0]
                return True
            return any(zero_axis(v) for v in node.values())
        return isinstance(node, list) and any(zero_axis(v) for v in node)

    assert zero_axis(data)
    path.write_text(json.dumps(data))
    with pytest.raises(SceneFormatError, match="axis"):
        ViewerServer(out_dir)


def test_busy_or_bad_ports_are_one_line_errors(out_dir, capsys):
    from funart.cli import main

    with ViewerServer(out_dir) as server:
        port = server.httpd.server_address[1]
        with pytest.raises(InputError, match="in use"):
            ViewerServer(out_dir, port=port)
        assert main(["view", str(out_dir), "--port", str(port)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "in use" in err[0]
    with pytest.raises(SystemExit) as exit_info:
        main(["view", str(out_dir), "--port", "99999"])
    assert exit_info.value.code == 2 and "0 to 65535" in capsys.readouterr().err
    assert main(["view", str(out_dir), "--host", "no-such-host.invalid"]) == 2
    assert "cannot listen on no-such-host.invalid" in capsys.readouterr().err
