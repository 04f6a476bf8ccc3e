"""Serve an output folder (scene_graph.json + meshes) and the viewer page on localhost."""

from __future__ import annotations

import contextlib
import errno
import functools
import http.server
import logging
import socket
import threading
from pathlib import Path
from urllib.parse import unquote, urlparse

from funart.errors import InputError

log = logging.getLogger(__name__)
STATIC = Path(__file__).parent / "static"
SCENE_FILE = "scene_graph.json"


class _Handler(http.server.SimpleHTTPRequestHandler):
    """``/`` and ``/static/*`` from the package; ``/data/*`` from the output folder (read-only).

    Requests whose Host header is not an address this server is bound to are refused (421), so a
    page on another site cannot reach it through DNS rebinding; folders are never listed (404)."""

    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map, ".js": "text/javascript", ".ply": "application/octet-stream"}

    def __init__(self, *args, data_dir: Path, allowed_hosts: frozenset[str], **kwargs):
        self.data_dir = data_dir
        self.allowed_hosts = allowed_hosts
        super().__init__(*args, directory=str(STATIC), **kwargs)

    def _host_ok(self) -> bool:
        if (self.headers.get("Host") or "").strip().lower() in self.allowed_hosts:
            return True
        self.send_error(421, "Misdirected Request: unexpected Host header")
        return False

    def do_GET(self) -> None:
        if self._host_ok():
            super().do_GET()

    def do_HEAD(self) -> None:
        if self._host_ok():
            super().do_HEAD()

    def list_directory(self, path):
        self.send_error(404, "Not Found")
        return None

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


def _allowed_hosts(host: str, port: int) -> frozenset[str]:
    """The Host header values of requests addressed to this server (``host:port``; for a loopback
    or wildcard bind also ``localhost``)."""
    names = {host}
    if host in ("127.0.0.1", "::1", "localhost", "0.0.0.0", "::"):
        names |= {"localhost", "127.0.0.1", "::1"}
    if host in ("0.0.0.0", "::"):
        names |= {socket.gethostname()}
        with contextlib.suppress(OSError):
            names |= {a[4][0] for a in socket.getaddrinfo(socket.gethostname(), None)}
    out = set()
    for name in names:
        name = name.lower()
        shown = f"[{name}]" if ":" in name else name
        out |= {f"{shown}:{port}"} | ({shown} if port == 80 else set())
    return frozenset(out)


class ViewerServer:
    """A threaded HTTP server (on 127.0.0.1 unless ``host`` says otherwise) for one output folder,
    whose scene graph is loaded and validated before it is served; use as a context manager."""

    def __init__(self, out_dir: str | Path, port: int = 0, host: str = "127.0.0.1"):
        from funart.scene import load_scene

        out_dir = Path(out_dir)
        if not (out_dir / SCENE_FILE).is_file():
            raise InputError(f"{out_dir}: no {SCENE_FILE} here (expected the output folder of funart run/predict/assets)")
        load_scene(out_dir)  # SceneFormatError for what the page would draw wrong (a zero axis, a broken mesh)
        if not 0 <= port <= 65535:
            raise InputError(f"viewer port: expected 0 to 65535, got {port}")
        try:
            self.httpd = http.server.ThreadingHTTPServer((host, port), functools.partial(_Handler, data_dir=out_dir, allowed_hosts=frozenset()))
        except OSError as exc:
            raise InputError(f"viewer: cannot listen on {host}:{port} ({exc.strerror or exc})"
                             + ("; the port is in use, choose another with --port (0: any free port)" if exc.errno == errno.EADDRINUSE else "")) from None
        bound = self.httpd.server_address[1]
        self.httpd.RequestHandlerClass = functools.partial(_Handler, data_dir=out_dir, allowed_hosts=_allowed_hosts(host, bound))
        self.host = host
        self.thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        port = self.httpd.server_address[1]
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else "[::1]" if self.host == "::" else self.host
        return f"http://{f'[{host}]' if ':' in host and not host.startswith('[') else host}:{port}/"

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


def serve(out_dir: str | Path, port: int = 8000, open_browser: bool = False, host: str = "127.0.0.1") -> None:
    """Serve until interrupted (the ``funart view`` command)."""
    server = ViewerServer(out_dir, port=port, host=host)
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
