"""``funart view OUT_DIR``: the interactive viewer on localhost."""

from __future__ import annotations

import argparse

from funart.cli import command, existing_path, port_number


def _configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("out_dir", type=existing_path, help="an output folder holding scene_graph.json (funart run / demo / assets)")
    p.add_argument("--port", type=port_number, default=8000, help="port (default 8000; 0 = any free port)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1, this machine only; 0.0.0.0 serves the scene to the network)")
    p.add_argument("--open", action="store_true", help="open the page in the default browser")


@command("view", "Serve an interactive 3D viewer of a scene graph (parts, FIEs, joint sliders) on localhost", _configure)
def run(args: argparse.Namespace) -> int:
    from funart.viewer import serve

    serve(args.out_dir, port=args.port, open_browser=args.open, host=args.host)
    return 0
