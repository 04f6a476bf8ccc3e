"""``funart train recon --smoke``: one small funart-synth-train scene captured, fused and turned
into reconstructed-TSDF training examples the predictor's training reads."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from funart.cli import main as cli
from funart.train import recon as mod

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def smoke_work(tmp_path_factory):
    pytest.importorskip("torch")
    pytest.importorskip("funart.backbone")
    if not (REPO / "assets" / "native_scvae" / "encoder.safetensors").is_file():
        pytest.skip("the shipped native SC-VAE (assets/native_scvae) is absent")
    work = tmp_path_factory.mktemp("rc_work")
    assert cli(["train", "recon", "--recipe", "smoke", "--work", str(work), "--scenes", "0:1", "--smoke"]) == 0
    return mod, work


def test_smoke_examples_load_and_select_the_cpu_preset_sizes(smoke_work):
    from funart.fsio import read_npz
    from funart.model.config import MOVABLE_CLASSES, get_preset
    from funart.train.store import read_example

    mod, work = smoke_work
    cfg = get_preset("cpu")
    train = work / "examples" / "train"
    paths = sorted(p for p in train.glob("rc_*.npz") if not p.name.endswith(".sel.npz"))
    assert paths, "the smoke scene gave no example"
    manifest = json.loads((work / "recon" / "manifest.json").read_text())
    assert manifest["summary"]["scenes"] == 1
    assert [e["name"] for e in manifest["examples"]] == [p.stem for p in paths]
    for p in paths:
        ex = read_example(p)
        assert ex.name == p.stem
        assert ex.tokens.f0.shape[1] == cfg.f0_dim and ex.tokens.z.shape[1] == cfg.z_dim
        assert ex.tokens.canon is not None
        assert len(list(train.glob(f"{p.stem}.*.done"))) == 1
        sel = read_npz(train / f"{p.stem}.sel.npz")
        si, li = sel["surface_index"].astype(np.int64), sel["latent_index"].astype(np.int64)
        assert int(sel["num_surface"].reshape(-1)[0]) == cfg.num_surface_tokens
        assert int(sel["num_latent"].reshape(-1)[0]) == cfg.num_latent_tokens
        # FPS pads with repeats to exactly N when the object has fewer cells
        assert len(si) == cfg.num_surface_tokens and len(np.unique(si)) == min(cfg.num_surface_tokens, ex.tokens.num_surface)
        assert len(li) == cfg.num_latent_tokens and len(np.unique(li)) == min(cfg.num_latent_tokens, len(ex.tokens.z))
        assert si.max() < ex.tokens.num_surface and li.max() < len(ex.tokens.z)
        # the instances have masks on the object: movable parts cover some, not all, of its voxels
        movable = np.flatnonzero(np.isin(ex.instances.classes, MOVABLE_CLASSES))
        assert len(movable) >= 1
        on = ex.part_instance >= 0
        assert 0 < on.sum() < len(on)
        assert set(np.unique(ex.part_instance[on])) <= set(movable.tolist())
        assert (ex.part_instance[si] >= 0).any()  # and the selection sees them
        assert np.allclose(np.linalg.norm(ex.instances.axis[movable], axis=1), 1.0, atol=1e-6)
        # their origins lie near the object in its canonical frame (the cube [-0.5, 0.5]^3)
        assert np.all(np.abs(ex.instances.origin[movable]) < 1.0)
        meta = next(e for e in manifest["examples"] if e["name"] == p.stem)
        assert 0.0 < meta["label_coverage"] <= 1.0 and 0.0 <= meta["label_coverage_exact"] <= meta["label_coverage"]
        assert meta["voxels"] == ex.tokens.num_surface


def test_rerun_skips_finished_scenes_and_the_trainer_reads_the_selection(smoke_work, terminal):
    mod, work = smoke_work
    train = work / "examples" / "train"
    before = {p.name: p.stat().st_mtime_ns for p in train.iterdir()}
    assert cli(["train", "recon", "--recipe", "smoke", "--work", str(work), "--scenes", "0:1", "--smoke"]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in train.iterdir()} == before
    assert "recon scenes" in terminal.text() and "1/1" in terminal.text()  # the skipped scene still steps the bar
    drawn = terminal.text()
    assert cli(["train", "recon", "--recipe", "smoke", "--work", str(work), "--scenes", "0:1", "--smoke", "--quiet"]) == 0
    assert terminal.text() == drawn

    from funart.train.config import TrainConfig
    from funart.train.fit import SelectionTrainer, selections_in
    from funart.train.prepare import model_config, split_examples

    examples = split_examples(work, "train")
    cfg = model_config("cpu")
    prepared = SelectionTrainer(cfg, TrainConfig(device="cpu"), selections=selections_in(work, ["train"])).prepare(examples)
    for p in prepared:
        assert p.selected.f0.shape == (cfg.num_surface_tokens, cfg.f0_dim) or p.selected.f0.shape[0] < cfg.num_surface_tokens
        assert p.targets.masks.shape[0] >= 1 and bool((p.targets.masks.sum(1) > 0).all())


def test_scene_ranges_and_held_out_seeds():
    from funart.errors import ConfigError

    assert mod.parse_scenes("4:12") == range(4, 12) and mod.parse_scenes("7") == range(7, 8)
    for bad in ("5:5", "x:3", "-1:2"):
        with pytest.raises(ConfigError):
            mod.parse_scenes(bad)
    held = mod.held_out_scene_seeds()
    assert 200000 in held and 400000 in held and not any(s < 100000 for s in held)
