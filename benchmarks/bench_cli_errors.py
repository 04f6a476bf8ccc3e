"""Every bad input issue #19 lists (items 4 and 6) through the real ``funart`` command: exit code,
lines on stderr, whether a Python repr or traceback shows, and the wall time to the answer.

    python benchmarks/bench_cli_errors.py                       # this checkout's .venv/bin/funart
    python benchmarks/bench_cli_errors.py --funart /work/main/.venv/bin/funart --funart .venv/bin/funart

Each case should end with exit code 2 and one line on stderr, before any work: the time is that of
the whole command (Python start-up and imports included). A PartNet-Mobility twin (pm-val 7167's own
URDF) is used when ``../shared`` has it. Prints a markdown table; JSON lines go to
benchmarks/results/cli_errors.jsonl.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import REPO, git_sha

PYTHON_REPR = re.compile(r"Traceback|PosixPath\(|WindowsPath\(|np\.\w+\(|array\(|\['|\{'|\('")
PM_TWIN = REPO.parent / "shared" / "data" / "partnet-mobility" / "7167" / "mobility.urdf"


def _fixtures(root: Path, funart: str) -> dict[str, Path]:
    """A procedural cabinet scene, a 2-frame capture of it, its edited copies and an XML file with entities."""
    from funart.procgen import generate_object
    from funart.scene import Room, SceneGraph, save_scene

    scene = root / "scene"
    save_scene(SceneGraph("s", [generate_object("base_cabinet", 0, name="cab")], room=Room(2.5, 2.5)), scene)
    subprocess.run([funart, "capture", str(scene), "--out", str(root / "seq"), "--frames", "2", "--width", "24", "--height", "16", "--quiet"],
                   check=True, capture_output=True)
    out = {"scene": scene, "seq": root / "seq"}
    edits = {
        "escape": lambda o: o.update(base_mesh="../../../../etc/hostname"),
        "absolute": lambda o: o.update(base_mesh="/etc/hostname"),
        "range20": lambda o: next(p for p in o["parts"] if p["joint"]["type"] == "revolute")["joint"].update(lower=0.0, upper=20.0),
    }
    for name, edit in edits.items():
        shutil.copytree(scene, root / name)
        (root / name / "funart_output.json").unlink(missing_ok=True)
        data = json.loads((root / name / "scene_graph.json").read_text())
        edit(data["objects"][0])
        (root / name / "scene_graph.json").write_text(json.dumps(data))
        out[name] = root / name
    (root / "xxe.urdf").write_text('<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY host SYSTEM "file:///etc/hostname">]>\n'
                                   '<robot name="r"><link name="&host;"/></robot>\n')
    (root / "fusion.json").write_text(json.dumps({"a": 0.0, "bb": 1.0}))
    (root / "file").write_text("x")
    out.update(xxe=root / "xxe.urdf", fusion=root / "fusion.json", file=root / "file")
    return out


def _cases(f: dict[str, Path], tmp: Path, busy_port: int) -> list[tuple[str, list[str]]]:
    from funart.scene import load_scene

    door = next(p for p in load_scene(f["scene"]).object("cab").parts if p.joint.type == "revolute")
    cases = [
        *[(f"{c} --out /proc/x", [c, str(f["scene" if c == "capture" else "seq"]), "--out", "/proc/x"]) for c in ("map", "run", "capture")],
        *[(f"{c} --out FILE/x", [c, str(f["scene" if c == "capture" else "seq"]), "--out", f"{f['file']}/x"]) for c in ("map", "run", "capture")],
        ("plan --json /proc/x.json", ["plan", str(f["scene"]), f"cab/{door.name}=0.1", "--json", "/proc/x.json"]),
        ("run --device tpu", ["run", str(f["seq"]), "--out", str(tmp / "o"), "--device", "tpu"]),
        ("predict --device tpu", ["predict", str(f["scene"]), "--out", str(tmp / "o"), "--device", "tpu"]),
        ("view --port 99999", ["view", str(f["scene"]), "--port", "99999"]),
        ("view --port BUSY", ["view", str(f["scene"]), "--port", str(busy_port)]),
        ("plan unknown part", ["plan", str(f["scene"]), "cab/nothing=0.1"]),
        ("check --tolerance-mm -5", ["check", str(f["scene"]), "--out", str(tmp / "o"), "--tolerance-mm", "-5"]),
        ("scene mesh ../../etc/hostname", ["check", str(f["escape"]), "--out", str(tmp / "o")]),
        ("scene mesh /etc/hostname", ["export", str(f["absolute"]), "--out", str(tmp / "o")]),
        ("URDF with XML entities", ["check", str(f["xxe"]), "--out", str(tmp / "o")]),
        ("check --fusion unknown keys", ["check", str(f["scene"]), "--out", str(tmp / "o"), "--fusion", str(f["fusion"])]),
        ("plan value far outside the range", ["plan", str(f["scene"]), f"cab/{door.name}={door.joint.limits[1] + 3.0}"]),
        ("revolute range of 20 rad", ["check", str(f["range20"]), "--out", str(tmp / "o")]),
        ("predict --resolution 100", ["predict", str(f["scene"]), "--out", str(tmp / "o"), "--resolution", "100"]),
    ]
    if PM_TWIN.is_file():
        obj = "partnet_dc5c91c8c01b1c8c506c648223cdabe9"
        cases += [("PM twin: plan unknown part", ["plan", str(PM_TWIN), f"{obj}/nope=0.1"]),
                  ("PM twin: plan 40 rad", ["plan", str(PM_TWIN), f"{obj}/joint_0=40"]),
                  ("PM twin: check --plan unknown part", ["check", str(PM_TWIN), "--out", str(tmp / "o"), "--plan", f"{obj}/nope=0.1"])]
    return cases


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--funart", action="append", default=None, help="funart executables to compare (default this checkout's .venv/bin/funart)")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per case")
    args = ap.parse_args()
    executables = args.funart or [str(REPO / ".venv" / "bin" / "funart")]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    results = []
    with tempfile.TemporaryDirectory(prefix="funart-cli-errors-") as td, socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        root = Path(td)
        fixtures = _fixtures(root, executables[0])
        for exe in executables:
            for name, argv in _cases(fixtures, root, busy.getsockname()[1]):
                shutil.rmtree(root / "o", ignore_errors=True)
                t0 = time.perf_counter()
                try:
                    done = subprocess.run([exe, *argv], capture_output=True, text=True, env=env, timeout=args.timeout)
                    rc, err = done.returncode, done.stderr.strip().splitlines()
                except subprocess.TimeoutExpired:
                    rc, err = None, ["(timed out)"]
                row = {"funart": exe, "case": name, "exit": rc, "stderr_lines": len(err), "repr": bool(PYTHON_REPR.search("\n".join(err))),
                       "seconds": round(time.perf_counter() - t0, 2), "written": (root / "o").exists(), "message": err[-1][:160] if err else ""}
                results.append(row)
                print(json.dumps(row), file=sys.stderr)
    (REPO / "benchmarks" / "results").mkdir(parents=True, exist_ok=True)
    with open(REPO / "benchmarks" / "results" / "cli_errors.jsonl", "a") as fh:
        for row in results:
            fh.write(json.dumps({**row, "commit": git_sha()}) + "\n")
    print("| case | " + " | ".join(f"{Path(e).parents[2].name}: exit, lines, repr, s" for e in executables) + " |")
    print("|---|" + "---|" * len(executables))
    for name in dict.fromkeys(r["case"] for r in results):
        cells = []
        for exe in executables:
            r = next(x for x in results if x["funart"] == exe and x["case"] == name)
            cells.append(f"{r['exit']}, {r['stderr_lines']}, {'REPR' if r['repr'] else 'no'}, {r['seconds']:.1f}" + (", WROTE OUT" if r["written"] else ""))
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
