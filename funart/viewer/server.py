"""Serve an output folder (scene_graph.json + meshes) and the viewer page on localhost."""

from __future__ import annotations

import functools
import http.server
import logging
import threading
from pathlib import Path
from urllib.parse import unquote, urlparse

from funart.errors import InputError

log = logging.getLogger(__name__)
STATIC = Path(__file__).parent / "static"
SCENE_FILE = "scene_graph.json"


class _Handler(http.server.SimpleHTTPRequestHandler):
    """``/`` and ``/static/*`` from the package; ``/data/*`` from the output folder (read-only)."""

    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map, ".js": "text/javascript", ".ply": "application/octet-stream"}

    def __init__(self, *args, data_dir: Path, **kwargs):
        self.data_dir = data_dir
        super().__init__(*args, directory=str(STATIC), **kwargs)

    def translate_path(self, path: str) -> str:
        parsed = unquote(urlparse(path).path)
        if parsed.startswith("/data/"):
            target = (self.data_dir / parsed[len("/data/") :]).resolve()
            if self.data_dir.resolve() not in target.parents and target != self.data_dir.resolve():
                return str(self.data_dir / "__outside__")  # 404 for path traversal
            return str(target)
        if parsed in ("", "/"):
            return str(STATIC / "index.html")
        if parsed.startswith("/static/"):
            target = (STATIC / parsed[len("/static/") :]).resolve()
            return str(target) if STATIC.resolve() in target.parents else str(STATIC / "__outside__")
        return str(STATIC / "__not_served__")

    def end_headers(self) -> None:
        self.send_header("Cache-Control", "no-store")
        super().end_headers()

    def log_message(self, fmt: str, *args) -> None:
        log.debug("viewer: " + fmt, *args)


class ViewerServer:
    """A threaded HTTP server on 127.0.0.1 for one output folder; use as a context manager."""

    def __init__(self, out_dir: str | Path, port: int = 0, host: str = "127.0.0.1"):
        out_dir = Path(out_dir)
        if not (out_dir / SCENE_FILE).is_file():
            raise InputError(f"{out_dir}: no {SCENE_FILE} here (expected the output folder of funart run/predict/assets)")
        handler = functools.partial(_Handler, data_dir=out_dir)
        self.httpd = http.server.ThreadingHTTPServer((host, port), handler)
        self.thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self.httpd.server_address[:2]
        return f"http://{host}:{port}/"

    def start(self) -> "ViewerServer":
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()
        return self

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()

    def __enter__(self) -> "ViewerServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def serve(out_dir: str | Path, port: int = 8000, open_browser: bool = False) -> None:
    """Serve until interrupted (the ``funart view`` command)."""
    server = ViewerServer(out_dir, port=port)
    print(f"FunArt viewer for {out_dir} at {server.url}  (Ctrl-C to stop)", flush=True)
    if open_browser:
        import webbrowser

        webbrowser.open(server.url)
    try:
        server.httpd.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.httpd.server_close()
