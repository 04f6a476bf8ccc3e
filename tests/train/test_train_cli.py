"""``funart train``: recipes, data sources with explicit splits, resumable stages, and the
reproduction of the old training script's runs at the same seed."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from funart.cli import main as cli
from funart.errors import ConfigError
from funart.train.evaluate import objects_right
from funart.train.fit import keep_train_example, repeat_pm
from funart.train.recipe import load_recipe

pytest.importorskip("torch")

REFERENCE = Path(__file__).with_name("data") / "old_script_reference.json"
SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "partnet-mobility"

TINY_RECIPE = """
[data]
preset = "tiny"

[[data.sources]]
kind = "synthetic"
split = "train"
count = 6
prefix = "pg"

[[data.sources]]
kind = "synthetic"
split = "val_pg"
count = 2
seed = 1
prefix = "val"

[[stages]]                # the old script's defaults, where today's (the paper's) differ
name = "a"
loss = { cls = 2.0, score_unmatched = false, origin_parts = "rotational" }
train = { epochs = 2, batch_size = 2, lr = 1e-3, warmup_steps = 2, motion_warmup_epochs = 1.0, log_every = 0, min_lr_ratio = 0.01, grad_clip_norm = 1.0 }

[[stages]]
name = "b"
init_from = "previous"
loss = { dice = 5, cls = 2.0, score_unmatched = false, origin_parts = "rotational" }
model = { dropout = 0.1 }
train = { epochs = 1, batch_size = 2, lr = 5e-4, warmup_steps = 1, motion_warmup_epochs = 0.0, token_resample = 0.5, log_every = 0, min_lr_ratio = 0.01, grad_clip_norm = 1.0 }
"""


def _run_record(run: Path) -> dict:
    from safetensors.numpy import load_file

    state = json.loads((run / "checkpoints" / "last" / "state.json").read_text())
    hist = [{k: v for k, v in h.items() if not k.endswith("_s") and k != "lr"} for h in state["history"]]
    t = load_file(str(run / "model.safetensors"))
    return {"history": hist, "global_step": state["global_step"],
            "weights_sha256": hashlib.sha256(b"".join(t[k].tobytes() for k in sorted(t))).hexdigest()}


def test_a_tiny_two_stage_recipe_reproduces_the_old_training_script(tmp_path):
    """The reference was made by benchmarks/train_predictor.py (removed; commit 5a7668c) on the
    same synthetic examples: ``train --preset tiny --batch-size 2 --threads 1 --log-every 0 --run a
    --epochs 2 --lr 1e-3 --warmup-steps 2 --motion-warmup-epochs 1``, then ``--run b --epochs 1
    --lr 5e-4 --warmup-steps 1 --motion-warmup-epochs 0 --init-from a/checkpoints/last --loss
    dice=5 --set dropout=0.1 --token-resample 0.5``. Same seed, same data: the same losses at every
    epoch and the same weights."""
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(TINY_RECIPE)
    work = tmp_path / "work"
    assert cli(["train", "features", "--recipe", str(recipe), "--work", str(work)]) == 0
    assert cli(["train", "fit", "--recipe", str(recipe), "--work", str(work), "--all"]) == 0
    ref = json.loads(REFERENCE.read_text())
    for run in ("a", "b"):
        got = _run_record(work / run)
        assert got["global_step"] == ref[run]["global_step"]
        for mine, old in zip(got["history"], ref[run]["history"], strict=True):
            assert mine.keys() == old.keys()
            for k in mine:
                if old[k] is None:
                    assert mine[k] is None, (run, mine["epoch"], k)
                else:
                    assert mine[k] == pytest.approx(old[k], rel=1e-5, abs=1e-7, nan_ok=True), (run, mine["epoch"], k)
        assert got["weights_sha256"] == ref[run]["weights_sha256"], f"stage {run}: the weights differ from the old script's"
    # resumable: a second call trains nothing more and leaves the weights as they are
    before = _run_record(work / "b")
    assert cli(["train", "fit", "--recipe", str(recipe), "--work", str(work), "--stage", "b"]) == 0
    assert _run_record(work / "b") == before


def test_fit_refuses_a_work_folder_whose_examples_two_backbones_made(tmp_path, capsys):
    """features writes <name>.<backbone_id[:12]>.done beside each example; a second features run
    with another backbone into the same work folder would mix two feature spaces in one fit."""
    recipe = tmp_path / "tiny.toml"
    recipe.write_text(TINY_RECIPE)
    work = tmp_path / "work"
    base = ["--recipe", str(recipe), "--work", str(work)]
    assert cli(["train", "features", *base]) == 0
    for i in range(6):  # the features run of backbone A made the training examples ...
        (work / "examples" / "train" / f"pg_{i}.aaaaaaaaaaaa.done").write_text("A")
    (work / "examples" / "val_pg" / "val_1.bbbbbbbbbbbb.done").write_text("B")  # ... and B one validation example
    capsys.readouterr()
    assert cli(["train", "fit", *base, "--stage", "a"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(work / "examples" / "val_pg") in err
    assert "aaaaaaaaaaaa" in err and "bbbbbbbbbbbb" in err and "val_1" in err
    assert not (work / "a").exists()  # nothing trained
    (work / "examples" / "val_pg" / "val_1.bbbbbbbbbbbb.done").unlink()
    assert cli(["train", "fit", *base, "--stage", "a"]) == 0  # one backbone (A) and unmarked examples: trains


def test_the_shipped_recipe_is_the_model_cards_five_stages():
    r = load_recipe("cpu_v4")
    assert [s.name for s in r.stages] == [f"stage{i}" for i in range(1, 6)]
    s1, s2, s5 = r.stage("stage1"), r.stage("stage2"), r.stage("stage5")
    assert (s1.train.epochs, s1.stop_after, s1.train.lr, s1.train.warmup_steps, s1.recon_scenes) == (50, 22, 1e-3, 100, "0:61")
    assert s1.init_from is None and all(s.init_from == "previous" for s in r.stages[1:])
    assert keep_train_example("rc_s240_oven0", s2.recon_scenes) and not keep_train_example("rc_s241_oven0", s2.recon_scenes)
    assert s5.model == {"dropout": 0.1} and s5.loss["cls_label_smoothing"] == 0.1 and s5.train.token_resample == 0.5
    assert r.val_splits == ["val_pg", "val_pm"] and r.reconstructed().scenes == [*range(199), *range(240, 244)]
    assert all(s.train.seed == 0 and s.train.device == "cpu" and s.train.torch_threads == 1 for s in r.stages)


@pytest.mark.shared
@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared is absent")
def test_the_shipped_recipe_makes_the_model_cards_examples(monkeypatch):
    import collections

    monkeypatch.chdir(Path(__file__).resolve().parents[2])  # the recipe's root is ../shared/..., read from the checkout
    specs = load_recipe("cpu_v4").specs()
    counts = collections.Counter((s.split, s.source) for s in specs)
    assert counts == {("train", "procgen"): 228, ("val_pg", "procgen"): 38, ("val_pm", "partnet"): 15, ("train", "partnet"): 88}
    assert len({s.name for s in specs}) == len(specs)


def test_the_shipped_v4_recipe_spells_out_its_non_paper_values():
    from funart.train.fit import loss_weights

    for s in load_recipe("cpu_v4").stages:
        w = loss_weights(s.loss)
        assert (w.cls, w.score_unmatched, w.origin_parts) == (2.0, False, "rotational"), s.name
        assert (s.train.min_lr_ratio, s.train.grad_clip_norm, s.train.batch_size) == (0.01, 1.0, 4), s.name


@pytest.mark.shared
@pytest.mark.skipif(not (SHARED.parent / "partnet-mobility-extra").is_dir(), reason="../shared is absent")
def test_two_partnet_roots_load_from_their_own_root_with_their_own_yaws(monkeypatch):
    import collections

    import numpy as np

    from funart.eval.splits import PM_EXTRA_HELDOUT_IDS, PM_HELDOUT_IDS

    monkeypatch.chdir(Path(__file__).resolve().parents[2])
    r = load_recipe("pm_v5")
    specs = r.specs()
    assert r.val_splits == ["val_pg", "val_pm", "val_pmx"] and len({s.name for s in specs}) == len(specs)
    held = set(PM_HELDOUT_IDS) | set(PM_EXTRA_HELDOUT_IDS)
    assert not {s.pm_id for s in specs if s.split == "train"} & held
    extra = [s for s in specs if s.name.startswith("pmx_")]
    assert extra and {str(r.source_of(s).root) for s in extra} == {"../shared/data/partnet-mobility-extra"}
    assert {str(r.source_of(s).root) for s in specs if s.name.startswith("pm_")} == {"../shared/data/partnet-mobility"}
    # yaw_seed: the extra set's yaws come from its own generator, so the sources before keep cpu_v4's names
    v4 = {s.name for s in load_recipe("cpu_v4").specs()}
    assert {s.name for s in specs if not s.name.startswith("pmx")} == v4
    rng = np.random.default_rng(202612)
    assert [s.yaw_quarters for s in extra if "_v1_" in s.name] == [int(rng.integers(1, 4)) for _ in range(len(extra) // 2)]
    assert collections.Counter(s.split for s in specs)["val_pmx"] == len(PM_EXTRA_HELDOUT_IDS)
    obj = r.source_of(extra[0]).load(extra[0])  # loads from the extra root, not the first PM source's
    assert obj is not None


def test_bad_recipes_name_the_field(tmp_path):
    bad = tmp_path / "bad.toml"
    for text, match in (
        ('[data]\nbackbon = "native"\n', r"\[data\]: unknown fields backbon; allowed"),
        ('[[data.sources]]\nkind = "lidar"\nsplit = "train"\n', "data.sources\\[0\\].kind: 'lidar'"),
        ('[[data.sources]]\nkind = "procedural"\nseeds = "0:2"\n', "data.sources\\[0\\].split"),
        ('[[data.sources]]\nkind = "procedural"\nsplit = "train"\nseeds = "3:1"\n', "seeds: '3:1'"),
        ('[[stages]]\nname = "a"\ntrain = { epoch = 3 }\n', r"stages\[0\].train: unknown fields epoch; allowed"),
        ('[[stages]]\nname = "a"\nrepeat_pm = 0\n', "repeat_pm: expected an integer >= 1"),
        ('[[stages]]\nname = "a"\n[[stages]]\nname = "a"\n', "unique"),
    ):
        bad.write_text(text)
        with pytest.raises(ConfigError, match=match):
            load_recipe(str(bad))
    with pytest.raises(ConfigError, match="not a shipped recipe"):
        load_recipe("no_such_recipe")
    assert cli(["train", "specs", "--recipe", "no_such_recipe"]) == 2


def test_stage_overrides_are_checked_when_the_stage_runs(tmp_path):
    from funart.train.fit import loss_weights
    from funart.train.prepare import model_config

    cfg = model_config("tiny", {"position_in_tokens": False, "dropout": 0.1, "origin_mode": "absolute"})
    assert cfg.position_in_tokens is False and cfg.dropout == 0.1 and cfg.origin_mode == "absolute"
    with pytest.raises(ConfigError, match="model overrides.*foo.*fields"):
        model_config("tiny", {"foo": 1})
    with pytest.raises(ConfigError, match="dropout"):
        model_config("tiny", {"dropout": 2})
    w = loss_weights({"dice": 5, "focal_alpha": 0.5, "focal_gamma": 0})
    assert (w.dice, w.focal_alpha, w.focal_gamma, w.mask_focal) == (5, 0.5, 0, 5.0)
    with pytest.raises(ConfigError, match="loss.*bce"):
        loss_weights({"bce": 5})
    with pytest.raises(ConfigError, match="LossWeights.aux"):
        loss_weights({"aux": "False"})  # a string is refused, not read as truthy


def test_recon_scene_and_stretched_copy_filters():
    keep = keep_train_example
    assert keep("pg_cab_s0_y0", "none") and not keep("rc_s3_cab0", "none") and keep("rc_s3_cab0", "all")
    assert keep("rc_s60_cab0", "0:61") and not keep("rc_s61_cab0", "0:61")
    # stretched PM copies pm_<id>_a<k>_y<yaw>: only k < pm_scaled; the plain PM examples always
    assert keep("pm_7310_v0_y0", "all") and keep("pm_7310_v1_y2", "all", 0) and not keep("pm_7310_a0_y1", "all")
    assert keep("pm_7310_a3_y1", "all", 4) and not keep("pm_7310_a4_y1", "all", 4)
    # mirrored / yaw-jittered copies, and the extra set's, count as stretched copies too
    assert keep("pm_7310_a1_y1_m_j-7", "all", 2) and not keep("pm_7310_a2_y0_m", "all", 2) and not keep("pmx_8867_a0_y3_j12", "all")
    for bad in ("5:x", "8:4"):
        with pytest.raises(ConfigError, match="recon_scenes"):
            keep("rc_s3_cab0", bad)


def test_stretched_pm_copies_leave_the_other_specs_alone(tmp_path, monkeypatch):
    import funart.datasets.partnet_mobility as pm
    from funart.eval.splits import PM_HELDOUT_IDS
    from funart.train.sources import PartNetSource

    held_out = sorted(PM_HELDOUT_IDS)[0]
    index = [SimpleNamespace(id=i, category=c) for i, c in (("7310", "Microwave"), (held_out, "Refrigerator"), ("45850", "StorageFurniture"))]
    monkeypatch.setattr(pm, "read_index", lambda root: index)
    import numpy as np

    def specs(scaled):
        src = PartNetSource("train", tmp_path, exclude=list(PM_HELDOUT_IDS), variants=2, scaled=scaled)
        return src.specs(np.random.default_rng(1234))

    plain, more = specs(0), specs(2)
    assert more[: len(plain)] == plain
    extra = more[len(plain):]
    assert {s.pm_id for s in plain} == {"7310", "45850"} and len(extra) == 4 and {s.pm_id for s in extra} == {"7310", "45850"}
    assert all(s.split == "train" and "_a" in s.name and s.scale != (1.0, 1.0, 1.0) for s in extra)
    assert all(1 / 1.3 <= f <= 1.3 for s in extra for f in s.scale)
    assert len({s.name for s in more}) == len(more)
    # mirrors and yaw jitter: drawn only when asked, so the stretch factors and yaws stay the copies'
    jittered = PartNetSource("train", tmp_path, exclude=list(PM_HELDOUT_IDS), variants=2, scaled=2, mirror=1.0,
                             yaw_jitter_deg=15).specs(np.random.default_rng(1234))
    assert jittered[: len(plain)] == plain
    for s in jittered[len(plain):]:
        assert s.name.endswith("_m" if not s.yaw_deg else f"_m_j{int(s.yaw_deg)}") and s.scale[0] < 0 and abs(s.yaw_deg) <= 15
    assert any(s.yaw_deg for s in jittered)
    for field, value in (("mirror", 1.5), ("yaw_jitter_deg", 90), ("mirror", True)):
        with pytest.raises(ConfigError, match=field):
            PartNetSource.from_table({"split": "train", "root": str(tmp_path), field: value}, "src")


def test_repeats_partnet_mobility_examples():
    names = ["pg_desk_s0_y0", "pm_41085_v0_y0", "rc_s3_oven1"]
    assert repeat_pm(names, 3, name=str) == ["pg_desk_s0_y0", *["pm_41085_v0_y0"] * 3, "rc_s3_oven1"]
    assert repeat_pm(names, 1, name=str) == names
    with pytest.raises(ConfigError, match="repeat_pm.*>= 1"):
        repeat_pm(names, 0, name=str)


def test_counts_objects_right():
    per_object = {
        "all_right": {"AP50": 1.0, "AP50 +axis": 1.0, "interactable AP50": 1.0},
        "axis_wrong": {"AP50": 1.0, "AP50 +axis": 0.5, "interactable AP50": 0.0},
        "one_missed": {"AP50": 0.5, "AP50 +axis": 0.5, "interactable AP50": None},
        "no_movable_gt": {"AP50": None, "AP50 +axis": None, "interactable AP50": None},
        "three_parts_right": {"AP50": 0.9999999999999999, "AP50 +axis": 1.0000000000000002, "interactable AP50": None},
    }
    assert objects_right(per_object) == {"objects": 4, "parts_right": 3, "parts_and_axes_right": 2, "objects_with_fies": 2, "fies_right": 1}


REAL_RECIPE = """
[data]
resolution = 32
preset = "cpu"

[[data.sources]]
kind = "procedural"
split = "train"
seeds = "0:1"
categories = ["base_cabinet", "wall_cabinet"]
yaw = "half-random"

[[data.sources]]
kind = "procedural"
split = "val_pg"
seeds = [100000]
categories = ["base_cabinet"]

[[stages]]
name = "only"
train = { epochs = 1, batch_size = 2, lr = 1e-3, warmup_steps = 1, motion_warmup_epochs = 0.0 }
"""


def test_every_step_runs_on_real_objects(tmp_path, terminal):
    """prepare -> features -> fit -> eval -> coverage -> export -> summary on two procedural
    objects (R = 32, the shipped native SC-VAE), each step resumable; prepare, features and eval
    step a bar once per object on a terminal, none with --quiet."""
    from funart.model.checkpoint import load_weights

    if not (Path(__file__).resolve().parents[2] / "assets" / "native_scvae" / "encoder.safetensors").is_file():
        pytest.skip("the shipped native SC-VAE is absent")
    recipe = tmp_path / "real.toml"
    recipe.write_text(REAL_RECIPE)
    work = tmp_path / "work"
    base = ["--recipe", str(recipe), "--work", str(work)]
    for step in ("prepare", "features"):
        assert cli(["train", step, *base]) == 0
        assert step in terminal.text() and "3/3" in terminal.text().split(step)[-1]
    drawn = terminal.text()
    assert cli(["train", "prepare", *base, "--quiet"]) == 0  # finds everything done
    assert terminal.text() == drawn
    metas = sorted(p.name for p in (work / "ovox").glob("*.meta.json"))
    assert len(metas) == 3 and all(not json.loads((work / "ovox" / m).read_text()).get("failed") for m in metas)
    assert {p.parent.name for p in (work / "examples").glob("*/*.sel.npz")} == {"train", "val_pg"}
    assert cli(["train", "fit", *base, "--stage", "only"]) == 0
    weights = work / "only" / "model.safetensors"
    assert cli(["train", "eval", *base, "--weights", str(weights), "--out", str(tmp_path / "eval.json")]) == 0
    assert "eval val_pg" in terminal.text() and "1/1" in terminal.text().split("eval val_pg")[-1]
    ev = json.loads((tmp_path / "eval.json").read_text())
    assert list(ev) == ["val_pg"] and ev["val_pg"]["num_objects"] == 1 and ev["val_pg"]["resolution"] == 32
    assert cli(["train", "coverage", *base, "--n", "64", "--limit", "1"]) == 0
    assert json.loads((work / "coverage.json").read_text())["table"]
    assert cli(["train", "export", *base, "--weights", str(tmp_path / "shipped.safetensors")]) == 0
    assert load_weights(tmp_path / "shipped.safetensors", "cpu").cfg.name == "cpu"
    assert cli(["train", "summary", *base, "--dst", str(tmp_path / "card")]) == 0
    summary = json.loads((tmp_path / "card" / "training.json").read_text())
    assert summary["epochs_done"] == 1 and summary["data"]["counts"] == {"train/procgen/base_cabinet": 1, "train/procgen/wall_cabinet": 1,
                                                                          "val_pg/procgen/base_cabinet": 1}


def test_partnet_sources_name_the_held_out_splits():
    """"pm-val" and "pm-extra-val" stand for the fixed held-out id lists (training excludes them)."""
    from funart.errors import ConfigError
    from funart.eval.splits import PM_EXTRA_HELDOUT_IDS, PM_HELDOUT_IDS
    from funart.train.sources import _ids

    assert _ids("pm-val", "x") == list(PM_HELDOUT_IDS) and _ids("pm-extra-val", "x") == list(PM_EXTRA_HELDOUT_IDS)
    with pytest.raises(ConfigError, match="pm-extra-val"):
        _ids("pm-nope", "x")
