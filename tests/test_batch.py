"""Batch mode on a real process pool and on a local Ray instance: faults (raise, worker killed,
timeout), resume from the output manifests, Ray's outputs equal to the pool's item for item
through ``funart batch generate | capture | run``, and Ctrl-C on a real subprocess.

Ray is installed by scripts/setup.sh (the ``ray`` extra); one local instance with 2 CPUs is
started for this module. The fault tasks below are importable by the workers (pool workers get
this process's sys.path; Ray workers get it through PYTHONPATH set before Ray starts).
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from funart.batch import BatchConfig, run_batch
from funart.cli import main
from funart.errors import ConfigError, InputError
from funart.fsio import atomic_output_dir
from funart.manifest import MANIFEST_NAME, read_manifest

HAS_RAY = importlib.util.find_spec("ray") is not None
needs_ray = pytest.mark.skipif(not HAS_RAY, reason="Ray not installed (extra funart[ray])")
BACKENDS = ["process", pytest.param("ray", marks=pytest.mark.skipif(not HAS_RAY, reason="Ray not installed (extra funart[ray])"))]


@pytest.fixture(scope="module")
def ray_local():
    """One local Ray instance (2 CPUs) for the module; shut down after its last test. Ray gives
    its node 30 s to register, which a heavily loaded machine can miss: then it is tried again."""
    import ray

    os.environ["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).parent), *filter(None, [os.environ.get("PYTHONPATH")])])
    for attempt in range(3):
        try:
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
            break
        except Exception as exc:
            ray.shutdown()
            if "timed out during startup" not in str(exc) or attempt == 2:
                raise
    yield ray
    ray.shutdown()


@pytest.fixture
def backend(request):
    if request.param == "ray":
        request.getfixturevalue("ray_local")
    return request.param


def _square(item: dict) -> dict:
    if item["x"] < 0:
        raise InputError(f"negative input {item['x']}")
    return {"y": item["x"] ** 2}


def _faulty(item: dict) -> dict:
    """Writes item["out"] atomically; item["fault"] = raise | die | hang | flag (fail until a file exists)."""
    with open(item["log"], "a") as fh:
        fh.write(f"{item['x']}\n")
    with atomic_output_dir(item["out"]) as tmp:
        (tmp / "half.txt").write_text("partial")
        fault = item.get("fault")
        if fault == "raise":
            raise RuntimeError(f"item {item['x']} broke on purpose")
        if fault == "die":
            os.kill(os.getpid(), signal.SIGKILL)
        if fault == "hang":
            time.sleep(3600)
        if fault == "flag" and not os.path.exists(item["flag"]):
            raise InputError(f"item {item['x']}: flag file missing")
        (tmp / "value.txt").write_text(str(item["x"] ** 2))
    return {"y": item["x"] ** 2}


def _calls(log: Path) -> list[int]:
    return sorted(int(x) for x in log.read_text().split()) if log.exists() else []


@pytest.mark.parametrize("backend", BACKENDS, indirect=True)
def test_square_keeps_order_and_failures(backend):
    results = run_batch(_square, [{"x": i} for i in (3, -1, 2, 5)], BatchConfig(backend=backend, workers=2))
    assert [r.index for r in results] == [0, 1, 2, 3]
    assert [r.status for r in results] == ["ok", "failed", "ok", "ok"]
    assert [r.output.get("y") for r in results] == [9, None, 4, 25]
    assert "negative input -1" in results[1].error


@pytest.mark.parametrize("backend", BACKENDS, indirect=True)
def test_raise_die_and_timeout_fail_alone(backend, tmp_path):
    log = tmp_path / "calls.txt"
    faults = {1: "raise", 3: "die", 4: "hang"}
    items = [{"x": i, "out": str(tmp_path / "out" / f"i{i}"), "log": str(log), "fault": faults.get(i)} for i in range(6)]
    results = run_batch(_faulty, items, BatchConfig(backend=backend, workers=2, timeout_s=8.0))
    assert [r.status for r in results] == ["ok", "failed", "ok", "failed", "failed", "ok"]
    assert "RuntimeError: item 1 broke on purpose" in results[1].error
    assert results[3].error.startswith("worker died"), results[3].error
    assert results[4].error.startswith("timed out: ran past the per-item timeout of 8 s"), results[4].error
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["i0", "i2", "i5"]  # no folder, no hidden temp of a failed item
    for i in (0, 2, 5):
        assert (out / f"i{i}" / "value.txt").read_text() == str(i * i)
        assert read_manifest(out / f"i{i}").status == "ok"


@pytest.mark.parametrize("backend", BACKENDS, indirect=True)
def test_resume_skips_what_the_manifests_say_is_done_and_redoes_the_rest(backend, tmp_path):
    log, flag, out = tmp_path / "calls.txt", tmp_path / "flag", tmp_path / "out"
    items = [{"x": i, "out": str(out / f"i{i}"), "log": str(log), "flag": str(flag), "fault": "flag" if i == 1 else None} for i in range(4)]
    cfg = BatchConfig(backend=backend, workers=2)
    assert [r.status for r in run_batch(_faulty, items, cfg)] == ["ok", "failed", "ok", "ok"]
    assert _calls(log) == [0, 1, 2, 3]
    # a folder that merely exists is not done: i2 loses its manifest (so FunArt no longer replaces
    # it: funart.outputs), i3's manifest is damaged (replaced)
    (out / "i2" / MANIFEST_NAME).unlink()
    (out / "i3" / MANIFEST_NAME).write_text(json.dumps({"schema": "someone-else"}))
    flag.touch()
    log.unlink()
    results = run_batch(_faulty, items, BatchConfig(backend=backend, workers=2, resume=True))
    assert [r.status for r in results] == ["skipped", "ok", "failed", "ok"]
    assert results[0].output["resume"].startswith("done ")
    assert "FunArt did not write" in results[2].error and (out / "i2" / "half.txt").is_file()
    assert _calls(log) == [1, 2, 3]
    assert [read_manifest(out / f"i{i}") is not None and read_manifest(out / f"i{i}").status for i in range(4)] == ["ok", "ok", False, "ok"]
    shutil.rmtree(out / "i2")  # the user removes it: the next resume writes it
    log.unlink()
    assert [r.status for r in run_batch(_faulty, items, BatchConfig(backend=backend, workers=2, resume=True))] == ["skipped", "skipped", "ok", "skipped"]
    assert _calls(log) == [2]


def test_bad_configs_are_one_line_errors():
    with pytest.raises(ConfigError, match="Available tasks"):
        run_batch("nope", [{}])
    with pytest.raises(ConfigError, match="backend"):
        BatchConfig(backend="slurm")
    with pytest.raises(ConfigError, match="needs --backend process or ray"):
        BatchConfig(backend="serial", timeout_s=3)
    with pytest.raises(ConfigError, match="by path, not by value"):
        run_batch(_square, [{"x": 1, "blob": "x" * 100_000}])
    with pytest.raises(ConfigError, match="no 'out' folder"):
        run_batch(_square, [{"x": 1}], BatchConfig(resume=True))


@pytest.mark.skipif(HAS_RAY, reason="Ray is installed: the missing-Ray message does not apply")
def test_ray_backend_without_ray_says_how_to_install():
    with pytest.raises(ConfigError, match="pip install"):
        run_batch(_square, [{"x": 1}], BatchConfig(backend="ray"))


@needs_ray
def test_ray_refuses_requests_no_node_can_hold(ray_local):
    with pytest.raises(ConfigError, match="no Ray node can hold one item"):
        run_batch(_square, [{"x": 1}], BatchConfig(backend="ray", cpus_per_item=64))


@needs_ray
def test_ray_results_are_small_and_the_requests_reach_the_task(ray_local):
    results = run_batch(_resources, [{"x": 0}], BatchConfig(backend="ray", cpus_per_item=0.5, memory_per_item=64 << 20))
    assert results[0].status == "ok", results[0].error
    assert results[0].output == {"CPU": 0.5, "memory": float(64 << 20)}


def _resources(item: dict) -> dict:
    import ray

    return {k: float(v) for k, v in ray.get_runtime_context().get_assigned_resources().items()}


# ------------------------------------------------------------------------------------------------
# the CLI: parity of Ray with the pool, resume, Ctrl-C
# ------------------------------------------------------------------------------------------------
TIMING_KEYS = {"seconds", "seconds_total", "created", "peak_rss_mb", "timings"}


def _strip(value):
    """A JSON value without timing fields (and with this run's root folder replaced by ROOT)."""
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def _tree(root: Path) -> dict[str, object]:
    """Every file under root: parsed JSON without timings (paths made relative), else bytes."""
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.name != "batch_report.json":
            rel = p.relative_to(root).as_posix()
            if p.suffix in (".json", ".html", ".md", ".usda", ".xml", ".urdf"):
                text = p.read_text().replace(str(root), "ROOT")
                if p.suffix in (".html", ".md"):  # for people: they show seconds and memory; the JSON next to them has every number
                    text = re.sub(r"[0-9]+(\.[0-9]+)?", "#", text)
                out[rel] = _strip(json.loads(text)) if p.suffix == ".json" else text
            else:
                out[rel] = p.read_bytes()
    return out


def _assert_same_items(a: Path, b: Path) -> None:
    ta, tb = _tree(a), _tree(b)
    assert sorted(ta) == sorted(tb)
    for rel in ta:
        if rel.endswith(MANIFEST_NAME):
            ma, mb = dict(ta[rel]), dict(tb[rel])
            ma.pop("config"), mb.pop("config")  # the batch root's config names its own --backend
            assert ma == mb, rel
        else:
            assert ta[rel] == tb[rel], rel


def _batch(*args: str) -> int:
    return main(["batch", *args, "--quiet"])


@needs_ray
def test_generate_capture_run_on_ray_equal_the_process_pool(ray_local, tmp_path, capsys):
    from test_run_pipeline import _write_tiny_backbone

    import torch

    from funart.model.checkpoint import save_weights
    from funart.model.config import get_preset
    from funart.model.predictor import FunArtPredictor

    gen = ["generate", "--scenes", "2", "--seed", "5", "--objects", "1"]  # each backend reads the pool's inputs after this
    cap = ["--frames", "6", "--width", "64", "--height", "48"]
    for backend in ("process", "ray"):
        assert _batch(*gen, "--out", str(tmp_path / backend / "gen"), "--backend", backend) == 0
        assert _batch("capture", str(tmp_path / "process" / "gen"), "--out", str(tmp_path / backend / "cap"), "--backend", backend, *cap) == 0
    _assert_same_items(tmp_path / "process" / "gen", tmp_path / "ray" / "gen")
    _assert_same_items(tmp_path / "process" / "cap", tmp_path / "ray" / "cap")
    report = json.loads((tmp_path / "ray" / "cap" / "batch_report.json").read_text())
    assert report["ok"] == 2 and [r["item"]["out"] for r in report["results"]] == [str(tmp_path / "ray" / "cap" / f"scene_0000{i}" / "ground_truth") for i in (5, 6)]

    torch.manual_seed(0)
    weights = save_weights(FunArtPredictor(get_preset("tiny")), tmp_path / "tiny.safetensors")
    _write_tiny_backbone(tmp_path / "bb")
    run = ["--weights", str(weights), "--backbone", str(tmp_path / "bb"), "--preset", "tiny", "--resolution", "32", "--min-frames", "1", "--min-score", "0"]
    seq_root = tmp_path / "process" / "cap" / "scene_00005"  # one item: the whole pipeline (CoACD, sweeps) is the slow part
    for backend in ("process", "ray"):
        assert _batch("run", str(seq_root), "--out", str(tmp_path / backend / "run"), "--backend", backend, *run) == 0
    _assert_same_items(tmp_path / "process" / "run", tmp_path / "ray" / "run")
    m = read_manifest(tmp_path / "ray" / "run" / "ground_truth")
    assert m.command == "run" and m.status == "ok" and m.inputs[0].path == str(seq_root / "ground_truth")
    assert json.loads((tmp_path / "ray" / "run" / "ground_truth" / "report.json").read_text())["num_objects"] == 1
    capsys.readouterr()


@needs_ray
def test_ray_address_connects_to_a_running_cluster(ray_local, tmp_path):
    """--ray-address: a separate ``funart batch`` process joins the module's Ray instance
    (started here, so a cluster is tested only locally) instead of starting its own."""
    address = ray_local.get_runtime_context().gcs_address
    cmd = [str(Path(sys.executable).with_name("funart")), "batch", "generate", "--scenes", "2", "--objects", "1", "--out", str(tmp_path / "gen"),
           "--backend", "ray", "--ray-address", address, "--cpus-per-item", "0.5", "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "2 items: 2 ok, 0 failed" in proc.stdout
    assert read_manifest(tmp_path / "gen").config["ray_address"] == address
    assert run_batch(_square, [{"x": 3}], BatchConfig(backend="ray"))[0].output == {"y": 9}  # the cluster it joined still serves


def test_cli_resume_and_a_failed_item(tmp_path, capsys):
    from funart.procgen import generate_object
    from funart.scene import Room, SceneGraph, save_scene

    for i in range(2):
        obj = generate_object("nightstand", i, name="ns0")
        obj.T_world_obj[:3, 3] = [1.0, 1.0, 0.0]
        save_scene(SceneGraph(f"s{i}", [obj], room=Room(2.5, 2.5)), tmp_path / "scenes" / f"s{i}")
    (tmp_path / "scenes" / "broken").mkdir()
    (tmp_path / "scenes" / "broken" / "scene_graph.json").write_text("{not json")
    args = ["capture", str(tmp_path / "scenes"), "--out", str(tmp_path / "seqs"), "--backend", "serial", "--frames", "3", "--width", "32", "--height", "24"]
    assert _batch(*args) == 2  # one item failed
    printed = capsys.readouterr().out
    assert "item 0 (" in printed and "broken" in printed and "3 items: 2 ok, 1 failed" in printed
    root = read_manifest(tmp_path / "seqs")
    assert root.command == "batch capture" and root.status == "failed" and root.error == "1 of 3 items failed"
    first = (tmp_path / "seqs" / "s0" / MANIFEST_NAME).read_text()
    assert _batch(*args, "--resume") == 2
    assert "3 items: 0 ok, 2 already done (--resume), 1 failed" in capsys.readouterr().out
    report = json.loads((tmp_path / "seqs" / "batch_report.json").read_text())
    assert [r["status"] for r in report["results"]] == ["failed", "skipped", "skipped"]
    assert (tmp_path / "seqs" / "s0" / MANIFEST_NAME).read_text() == first  # not rewritten
    assert _batch(*args[:-6], "--frames", "4", "--width", "32", "--height", "24", "--resume") == 2  # another setting: redone
    report = json.loads((tmp_path / "seqs" / "batch_report.json").read_text())
    assert [r["status"] for r in report["results"]] == ["failed", "ok", "ok"]
    capsys.readouterr()


def test_batch_refuses_to_write_over_its_inputs(tmp_path, capsys):
    from funart.procgen import generate_object
    from funart.scene import SceneGraph, save_scene

    save_scene(SceneGraph("s", [generate_object("nightstand", 0, name="ns0")]), tmp_path / "scenes")
    assert main(["batch", "capture", str(tmp_path / "scenes"), "--out", str(tmp_path / "scenes")]) == 2
    assert "is the input" in capsys.readouterr().err
    assert (tmp_path / "scenes" / "scene_graph.json").is_file()
    assert main(["batch", "capture", str(tmp_path / "scenes"), "--out", str(tmp_path / "scenes" / "seqs")]) == 2
    assert "inside the input" in capsys.readouterr().err


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            found.add(c)
            todo.append(c)
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _default_sigint() -> None:
    """The child gets Ctrl-C as from a foreground shell even when this test runs with SIGINT
    ignored (a runner started as ``cmd &`` ignores SIGINT, and its children inherit that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("backend", ["process", pytest.param("ray", marks=needs_ray)])
def test_ctrl_c_stops_the_batch_and_leaves_no_half_written_output(backend, tmp_path):
    out = tmp_path / "gen"
    cmd = [str(Path(sys.executable).with_name("funart")), "batch", "generate", "--scenes", "6", "--objects", "2", "--frames", "40",
           "--width", "96", "--height", "72", "--out", str(out), "--backend", backend, "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + 240
        while not (out.is_dir() and any(p.name.startswith(".scene_") for p in out.iterdir())):  # an item is being written
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no item started"
            time.sleep(0.1)
        workers = _descendants(proc.pid)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no temp folder left
    items = sorted(p for p in out.iterdir() if p.name.startswith("scene_"))
    assert len(items) < 6
    for item in items:  # whatever is there is complete
        assert read_manifest(item).status == "ok" and (item / "sequence" / "sequence.json").is_file()
    assert read_manifest(out).status == "failed" and read_manifest(out).error == "interrupted"
    assert json.loads((out / "batch_report.json").read_text())["not_run"] == 6 - len(items)
    time.sleep(1.0)
    assert not [p for p in workers if _alive(p)], "worker processes outlived the batch"



_KILLED_PARENT = """
import sys
sys.path.insert(0, sys.argv[1])
from test_batch import _faulty
from funart.batch import BatchConfig, run_batch
run_batch(_faulty, [{"x": 0, "out": sys.argv[2], "log": sys.argv[3], "flag": sys.argv[3], "fault": "hang"}], BatchConfig(workers=1))
"""


def test_pool_workers_die_with_a_sigkilled_batch_and_clean_up(tmp_path):
    log, out = tmp_path / "calls.txt", tmp_path / "out" / "i0"
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_PARENT, str(Path(__file__).parent), str(out), str(log)])
    try:
        deadline = time.monotonic() + 240
        while not (log.is_file() and out.parent.is_dir() and any(p.name.startswith(".i0.") for p in out.parent.iterdir())):
            assert proc.poll() is None and time.monotonic() < deadline, "the item did not start"
            time.sleep(0.1)
        workers = _descendants(proc.pid)
        assert workers
        proc.kill()  # SIGKILL: no handler of the batch runs; its worker sleeps in its item
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    deadline = time.monotonic() + 60
    while [p for p in workers if _alive(p)] and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [p for p in workers if _alive(p)], "a pool worker outlived its SIGKILLed batch"
    assert not list(out.parent.iterdir())  # the worker unwound its item: no temp folder, no output


def test_an_unreachable_ray_address_is_one_line_not_a_hang(tmp_path):
    """ray.init retries an address nothing listens on for minutes; the batch probes it first."""
    import socket

    from funart.batch import check_ray_address_reachable

    with socket.socket() as s:  # a port that was free a moment ago: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    for address in (f"127.0.0.1:{port}", f"ray://127.0.0.1:{port}"):
        with pytest.raises(ConfigError, match=f"nothing answers at the Ray address {re.escape(address)}"):
            check_ray_address_reachable(address, timeout_s=2.0)
    check_ray_address_reachable("auto")  # no socket named: left to Ray
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        check_ray_address_reachable(f"127.0.0.1:{server.getsockname()[1]}")
