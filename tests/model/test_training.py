"""Training: the loop reduces the loss on a planted synthetic set; resume equals an uninterrupted run."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from funart.errors import ConfigError, ModelError
from funart.model.checkpoint import load_weights
from funart.model.config import get_preset
from funart.model.predictor import FunArtPredictor
from funart.train.checkpoint import load_training_checkpoint
from funart.train.config import TrainConfig
from funart.train.data import TrainingExample, prepare_example
from funart.train.loop import Trainer
from funart.train.schedule import cosine_lr
from funart.train.synthetic import synthetic_examples


def _data(n, seed, cfg):
    return synthetic_examples(n, seed, f0_dim=cfg.f0_dim, z_dim=cfg.z_dim, n_points=160, n_latent=24)


def test_a_few_epochs_reduce_the_loss(tiny_cfg, tmp_path):
    train, val = _data(8, 0, tiny_cfg), _data(2, 1, tiny_cfg)
    cfg = TrainConfig(epochs=6, batch_size=4, lr=2e-3, warmup_steps=2, motion_warmup_epochs=2, grad_clip_norm=1.0, min_lr_ratio=0.01,
                      plot_every=100, device="cpu")
    result = Trainer(tiny_cfg, cfg).fit(train, val, tmp_path / "run")
    h = result.history
    assert len(h) == 6
    # the score term now covers the unmatched queries too, a part of the total that falls slowly
    assert h[-1]["train_total"] < 0.85 * h[0]["train_total"]
    assert h[-1]["val_total"] < h[0]["val_total"]
    assert h[-1]["train_mask_focal"] < h[0]["train_mask_focal"] and h[-1]["train_cls"] < h[0]["train_cls"]
    assert h[0]["motion_scale"] < h[-1]["motion_scale"] == 1.0
    run = tmp_path / "run"
    for name in ("curves.csv", "curves.json", "curves.png", "config.json", "model.safetensors", "checkpoints/last/state.json", "checkpoints/best/model.safetensors"):
        assert (run / name).is_file(), name
    assert (run / "curves.png").read_bytes()[:4] == b"\x89PNG"
    assert len(json.loads((run / "curves.json").read_text())) == 6
    assert (run / "curves.csv").read_text().splitlines()[0].startswith("epoch,step,train_total")
    assert load_weights(run / "model.safetensors", "tiny").cfg == tiny_cfg


def test_step_logging_and_its_validation(tiny_cfg, tmp_path, caplog):
    cfg = TrainConfig(epochs=1, batch_size=2, log_every=2, plot_every=100, device="cpu")
    with caplog.at_level("INFO", logger="funart.train.loop"):
        Trainer(tiny_cfg, cfg).fit(_data(4, 0, tiny_cfg), None, tmp_path / "r")
    assert [r.getMessage().split(" (")[0] for r in caplog.records if r.getMessage().startswith("step ")] == ["step 2"]
    with pytest.raises(ConfigError, match="log_every"):
        TrainConfig(log_every=-1)


def test_resume_continues_exactly(tiny_cfg, tmp_path):
    train = _data(6, 0, tiny_cfg)
    cfg = TrainConfig(epochs=3, batch_size=4, lr=1e-3, warmup_steps=1, motion_warmup_epochs=1, plot_every=100, device="cpu")
    straight = Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "a").model
    first = Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "b", stop_after=1)
    assert len(first.history) == 1 and not (tmp_path / "b" / "model.safetensors").exists()
    resumed = Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "b")
    assert resumed.start_epoch == 1 and len(resumed.history) == 3
    for (name, a), b in zip(straight.state_dict().items(), resumed.model.state_dict().values()):
        assert torch.equal(a, b), name
    # the optimiser state came back too
    model = FunArtPredictor(tiny_cfg)
    opt = torch.optim.AdamW(model.parameters())
    with pytest.raises(ModelError, match="does not match"):
        load_training_checkpoint(tmp_path / "b" / "checkpoints" / "last", model, opt)  # 1 param group vs 2


def test_warm_start_takes_the_weights_and_starts_a_new_schedule(tiny_cfg, tmp_path):
    train = _data(4, 0, tiny_cfg)
    cfg = TrainConfig(epochs=1, batch_size=4, lr=1e-3, warmup_steps=1, plot_every=100, device="cpu")
    first = Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "a").model
    warm = Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "b", stop_after=0, init_from=tmp_path / "a" / "checkpoints" / "last")
    assert warm.start_epoch == 0 and warm.history == []
    for (name, a), b in zip(first.state_dict().items(), warm.model.state_dict().values()):
        assert torch.equal(a, b), name
    config = json.loads((tmp_path / "b" / "config.json").read_text())
    assert config["init_from"].endswith("last") and len(config["train_examples"]) == 4
    cold = Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "c", stop_after=0).model
    assert not all(torch.equal(a, b) for a, b in zip(first.state_dict().values(), cold.state_dict().values()))


def test_warm_start_from_a_weights_file_takes_the_weights_with_fresh_moments(tiny_cfg, tmp_path):
    import dataclasses

    train = _data(4, 0, tiny_cfg)
    cfg = TrainConfig(epochs=1, batch_size=4, lr=1e-3, warmup_steps=1, plot_every=100, device="cpu")
    first = Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "a").model
    weights = tmp_path / "a" / "model.safetensors"  # what a release ships: no optimiser, no state
    warm = Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "b", stop_after=0, init_from=weights).model
    for (name, a), b in zip(first.state_dict().items(), warm.state_dict().values()):
        assert torch.equal(a, b), name
    trained = Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "c", init_from=weights)
    assert np.isfinite(trained.history[-1]["train_total"])
    other = dataclasses.replace(tiny_cfg, num_queries=tiny_cfg.num_queries + 1)
    with pytest.raises(ModelError, match="differing fields.*num_queries"):
        Trainer(other, cfg).fit(train, None, tmp_path / "d", stop_after=0, init_from=weights)
    with pytest.raises(ModelError, match="not a training checkpoint"):  # a plain load still wants the folder
        load_training_checkpoint(weights, FunArtPredictor(tiny_cfg))
    with pytest.raises(ModelError, match="does not exist .*or a weights file"):
        Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "e", stop_after=0, init_from=tmp_path / "nowhere.safetensors")


def test_training_checkpoint_of_another_preset_is_refused(tiny_cfg, tmp_path):
    cfg = TrainConfig(epochs=1, batch_size=4, plot_every=100, device="cpu")
    Trainer(tiny_cfg, cfg).fit(_data(4, 0, tiny_cfg), None, tmp_path / "r")
    other = get_preset("tiny", num_queries=4)
    with pytest.raises(ModelError, match="checkpoint was made with model preset 'tiny'"):
        load_training_checkpoint(tmp_path / "r" / "checkpoints" / "last", FunArtPredictor(other))
    (tmp_path / "r" / "checkpoints" / "last" / "state.json").write_text("{broken")
    with pytest.raises(ModelError, match="not valid JSON"):
        load_training_checkpoint(tmp_path / "r" / "checkpoints" / "last", FunArtPredictor(tiny_cfg))


def test_example_validation_and_targets(tiny_cfg):
    ex = _data(1, 3, tiny_cfg)[0]
    prep = prepare_example(ex, tiny_cfg)
    t = prep.targets
    assert t.masks.shape[1] == tiny_cfg.num_surface_tokens
    assert (t.masks.sum(1) > 0).all()  # instances without a sampled token are dropped
    # FIE tokens are also tokens of their owning part
    fie_rows = np.flatnonzero(ex.fie_instance >= 0)
    owners = ex.part_instance[fie_rows]
    assert (owners >= -1).all()
    with pytest.raises(ModelError, match="part_instance: instances .* wrong class"):
        TrainingExample("bad", ex.tokens, ex.fie_instance, ex.fie_instance, ex.instances)
    with pytest.raises(ModelError, match="expected shape"):
        TrainingExample("bad", ex.tokens, ex.part_instance[:-1], ex.fie_instance, ex.instances)


def test_cosine_schedule():
    assert cosine_lr(0, 100, 1.0, warmup_steps=10) == pytest.approx(0.1)
    assert cosine_lr(9, 100, 1.0, warmup_steps=10) == pytest.approx(1.0)
    assert cosine_lr(10, 100, 1.0, warmup_steps=10) == pytest.approx(1.0)
    assert cosine_lr(100, 100, 1.0, warmup_steps=10, min_lr_ratio=0.01) == pytest.approx(0.01)
    assert cosine_lr(55, 100, 1.0, warmup_steps=10, min_lr_ratio=0.0) == pytest.approx(0.5)


def test_examples_round_trip_on_disk(tiny_cfg, tmp_path):
    from funart.errors import InputError
    from funart.geometry import Canonicalization
    from funart.train.store import read_examples, write_examples

    exs = _data(2, 5, tiny_cfg)
    exs[0] = TrainingExample(exs[0].name, type(exs[0].tokens)(exs[0].tokens.f0, exs[0].tokens.f0_pos, exs[0].tokens.z, exs[0].tokens.z_pos,
                                                              canon=Canonicalization(np.array([1.0, 2.0, 3.0]), 2.5)),
                             exs[0].part_instance, exs[0].fie_instance, exs[0].instances)
    paths = write_examples(tmp_path / "ex", exs)
    first = paths[0].read_bytes()
    write_examples(tmp_path / "ex", exs)
    assert paths[0].read_bytes() == first  # deterministic bytes
    back = read_examples(tmp_path / "ex")
    for a, b in zip(exs, back):
        assert a.name == b.name
        np.testing.assert_array_equal(a.tokens.f0, b.tokens.f0)
        np.testing.assert_array_equal(a.part_instance, b.part_instance)
        np.testing.assert_array_equal(a.instances.limits, b.instances.limits)
    assert back[0].tokens.canon.scale == 2.5 and back[1].tokens.canon is None
    paths[1].write_bytes(b"broken")
    with pytest.raises(InputError, match="not a readable training example"):
        read_examples(tmp_path / "ex")


def test_warm_start_may_change_positions_dropout_and_token_counts_only(tiny_cfg, tmp_path):
    import dataclasses

    train = _data(4, 0, tiny_cfg)
    cfg = TrainConfig(epochs=1, batch_size=4, lr=1e-3, warmup_steps=1, plot_every=100, device="cpu")
    new = dataclasses.replace(tiny_cfg, position_in_tokens=True, dropout=0.1,
                              num_surface_tokens=2 * tiny_cfg.num_surface_tokens, num_latent_tokens=tiny_cfg.num_latent_tokens // 2)
    first = Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "a").model
    last = tmp_path / "a" / "checkpoints" / "last"
    warm = Trainer(new, cfg).fit(train, None, tmp_path / "b", stop_after=0, init_from=last)
    assert warm.model.cfg.position_in_tokens and not first.cfg.position_in_tokens
    assert warm.model.cfg.num_surface_tokens == 2 * first.cfg.num_surface_tokens
    for (name, a), b in zip(first.state_dict().items(), warm.model.state_dict().values()):
        assert torch.equal(a, b), name
    # the denser model trains from there (its examples carry N' tokens)
    denser = Trainer(new, cfg).fit(train, None, tmp_path / "d", init_from=last)
    assert np.isfinite(denser.history[-1]["train_total"])
    with pytest.raises(ModelError, match="checkpoint was made with model preset"):  # resuming is exact
        load_training_checkpoint(last, FunArtPredictor(new))
    for other in (get_preset("tiny", num_queries=4), dataclasses.replace(tiny_cfg, local_context_layers=1), dataclasses.replace(tiny_cfg, local_context_k=8)):
        field = next(k for k, v in other.to_dict().items() if tiny_cfg.to_dict()[k] != v)
        with pytest.raises(ModelError, match=f"differing fields.*{field}"):  # sizes and layers are never mutable
            Trainer(other, cfg).fit(train, None, tmp_path / "c", stop_after=0, init_from=last)


def test_token_resampling_trains_on_other_draws_and_stays_deterministic(tiny_cfg, tmp_path):
    train = _data(6, 0, tiny_cfg)
    plain = TrainConfig(epochs=2, batch_size=3, lr=1e-3, warmup_steps=1, plot_every=100, device="cpu")
    aug = TrainConfig(epochs=2, batch_size=3, lr=1e-3, warmup_steps=1, plot_every=100, device="cpu", token_resample=1.0)
    a = Trainer(tiny_cfg, aug).fit(train, None, tmp_path / "a").model
    b = Trainer(tiny_cfg, aug).fit(train, None, tmp_path / "b").model
    c = Trainer(tiny_cfg, plain).fit(train, None, tmp_path / "c").model
    assert all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values()))
    assert not all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), c.state_dict().values()))
    # the redrawn example carries targets gathered on its own tokens
    from funart.train.data import resample_example

    ex = train[0]
    prep = resample_example(ex, tiny_cfg, np.random.default_rng(0))
    rows = prep.selected.surface_index
    expected = np.stack([(ex.part_instance[rows] == g) | (ex.fie_instance[rows] == g) for g in range(ex.instances.num_instances)])
    np.testing.assert_array_equal(prep.targets.masks.numpy().astype(bool), expected[expected.any(1)])
    for bad in (-0.1, 1.5, True):
        with pytest.raises(ConfigError, match="token_resample"):
            TrainConfig(token_resample=bad)
    trainer = Trainer(tiny_cfg, aug)
    model, opt = trainer.new_model()
    with pytest.raises(ConfigError, match="raw training examples"):
        trainer.train_epoch(model, opt, trainer.prepare(train), 0, 0, 4)


def test_resume_continues_exactly_with_token_resampling_and_dropout(tiny_cfg, tmp_path):
    import dataclasses

    cfg_model = dataclasses.replace(tiny_cfg, dropout=0.1)
    train = _data(6, 0, cfg_model)
    cfg = TrainConfig(epochs=3, batch_size=4, lr=1e-3, warmup_steps=1, plot_every=100, device="cpu", token_resample=0.5)
    straight = Trainer(cfg_model, cfg).fit(train, None, tmp_path / "a").model
    Trainer(cfg_model, cfg).fit(train, None, tmp_path / "b", stop_after=1)
    resumed = Trainer(cfg_model, cfg).fit(train, None, tmp_path / "b").model
    for (name, a), b in zip(straight.state_dict().items(), resumed.state_dict().values()):
        assert torch.equal(a, b), name


def test_resuming_with_another_training_set_size_is_refused(tiny_cfg, tmp_path):
    train = _data(6, 0, tiny_cfg)
    cfg = TrainConfig(epochs=2, batch_size=4, plot_every=100, device="cpu")
    Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "r", stop_after=1)
    with pytest.raises(ConfigError, match="trained on 6 examples per epoch, this call passes 8"):
        Trainer(tiny_cfg, cfg).fit(train + train[:2], None, tmp_path / "r")  # e.g. another --repeat-pm


def test_label_smoothing_changes_the_class_loss_only():
    from funart.model.criterion import Criterion
    from funart.model.losses import LossWeights

    cfg = get_preset("tiny")
    data = _data(2, 0, cfg)
    from funart.train.data import collate

    tokens, targets = collate([prepare_example(e, cfg) for e in data])
    torch.manual_seed(0)
    with torch.no_grad():
        out = FunArtPredictor(cfg).eval()(tokens)
    plain = Criterion(LossWeights()).stage_losses(out.final, targets, Criterion(LossWeights()).matcher(out.final, targets))
    w = LossWeights(cls_label_smoothing=0.2)
    smooth = Criterion(w).stage_losses(out.final, targets, Criterion(w).matcher(out.final, targets))
    assert float(smooth.cls) != pytest.approx(float(plain.cls))
    assert float(smooth.dice) == pytest.approx(float(plain.dice)) and float(smooth.axis) == pytest.approx(float(plain.axis))
    with pytest.raises(ConfigError, match="cls_label_smoothing"):
        LossWeights(cls_label_smoothing=1.0)


def test_runs_saved_before_a_loss_field_existed_resume(tiny_cfg, tmp_path):
    train = _data(4, 0, tiny_cfg)
    cfg = TrainConfig(epochs=2, batch_size=4, plot_every=100, device="cpu")
    Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "r", stop_after=1)
    state_path = tmp_path / "r" / "checkpoints" / "last" / "state.json"
    state = json.loads(state_path.read_text())
    del state["loss_weights"]["cls_label_smoothing"]  # what a run of v3's code saved
    state_path.write_text(json.dumps(state))
    assert len(Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "r").history) == 2


def test_resuming_with_other_loss_weights_is_refused(tiny_cfg, tmp_path):
    from funart.model.losses import LossWeights

    train = _data(4, 0, tiny_cfg)
    cfg = TrainConfig(epochs=2, batch_size=4, plot_every=100, device="cpu")
    Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "r", stop_after=1)
    with pytest.raises(ConfigError, match="loss weights"):
        Trainer(tiny_cfg, cfg, LossWeights(dice=5.0)).fit(train, None, tmp_path / "r")
    assert len(Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "r").history) == 2


def test_checkpoints_from_before_the_token_options_load_with_them_off(tiny_cfg, tmp_path):
    import dataclasses

    from funart.model.checkpoint import save_weights

    model = FunArtPredictor(tiny_cfg)
    path = save_weights(model, tmp_path / "w.safetensors")
    from safetensors import safe_open
    from safetensors.torch import save_file

    with safe_open(str(path), framework="pt") as fh:
        meta, tensors = dict(fh.metadata()), {k: fh.get_tensor(k) for k in fh.keys()}
    config = json.loads(meta["config"])
    for field in ("position_in_tokens", "local_context_layers", "local_context_k"):
        del config[field]  # what weights v1 / v2 carry
    save_file(tensors, str(path), metadata={**meta, "config": json.dumps(config)})
    assert load_weights(path, preset="tiny").cfg.position_in_tokens is False
    with pytest.raises(ModelError, match="position_in_tokens"):
        load_weights(path, preset=dataclasses.replace(tiny_cfg, position_in_tokens=True))


class _RecordingOptimiser:
    """Stands in for AdamW: records the gradients each step() sees, changes nothing."""

    def __init__(self, model):
        self.model, self.param_groups, self.steps = model, [{"lr": 0.0}], []

    def zero_grad(self, set_to_none=True):
        self.model.zero_grad(set_to_none=set_to_none)

    def step(self):
        self.steps.append({n: p.grad.clone() for n, p in self.model.named_parameters() if p.grad is not None})


def test_gradient_accumulation_averages_the_micro_batches(tiny_cfg):
    from funart.model.criterion import Criterion
    from funart.train.data import collate

    train = _data(4, 0, tiny_cfg)
    cfg = TrainConfig(epochs=1, batch_size=3, micro_batch_size=1, grad_clip_norm=None, motion_warmup_epochs=0, device="cpu")
    trainer = Trainer(tiny_cfg, cfg)
    data = trainer.prepare(train)
    model, _ = trainer.new_model()
    opt = _RecordingOptimiser(model)
    _, steps = trainer.train_epoch(model, opt, data, epoch=0, global_step=0, total_steps=2)
    assert steps == 2 and len(opt.steps) == 2  # 4 examples in batches of 3: 3 + 1
    order = np.random.default_rng([cfg.seed, 0]).permutation(4)  # the epoch's shuffle
    crit = Criterion()
    for group, recorded in zip((order[:3], order[3:]), opt.steps):
        model.zero_grad()
        for j in group:
            tokens, targets = collate([data[j]])
            (crit(model(tokens), targets).total / len(group)).backward()
        for name, p in model.named_parameters():
            if p.grad is not None:
                torch.testing.assert_close(recorded[name], p.grad, rtol=1e-5, atol=1e-7)
    with pytest.raises(ConfigError, match="micro_batch_size"):
        TrainConfig(micro_batch_size=0)


def test_micro_batches_do_not_change_the_schedule(tiny_cfg, tmp_path):
    cfg = TrainConfig(epochs=2, batch_size=4, micro_batch_size=2, lr=1e-3, warmup_steps=0, plot_every=100, device="cpu")
    result = Trainer(tiny_cfg, cfg).fit(_data(6, 0, tiny_cfg), None, tmp_path / "run")
    assert [h["step"] for h in result.history] == [2, 4]  # batches of 4 (4 + 2 examples) -> 2 optimiser steps per epoch


def test_training_defaults_are_the_papers():
    p = TrainConfig()
    assert (p.lr, p.weight_decay, p.batch_size, p.epochs, p.motion_warmup_epochs) == (1e-3, 0.05, 64, 60, 10.0)
    assert p.warmup_steps == 0 and p.grad_clip_norm is None and p.min_lr_ratio == 0.0
    assert cosine_lr(0, 100, p.lr, p.warmup_steps, p.min_lr_ratio) == pytest.approx(1e-3)


def test_progress_counts_the_optimiser_steps_on_a_terminal_only(tiny_cfg, tmp_path, terminal):
    train = _data(4, 0, tiny_cfg)
    cfg = TrainConfig(epochs=2, batch_size=2, plot_every=100, device="cpu")
    Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "quiet", stop_after=1)
    assert terminal.text() == ""  # progress is off unless asked for
    Trainer(tiny_cfg, cfg).fit(train, None, tmp_path / "quiet", progress=True)  # resumed: epoch 2's 2 steps
    drawn = terminal.text()
    assert "train" in drawn and "4/4" in drawn and "epoch 2/2" in drawn and "epoch 1/2" not in drawn
