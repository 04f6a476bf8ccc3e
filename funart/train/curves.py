"""Training curves: one record per epoch, written as CSV, JSON and a PNG plot (matplotlib, Agg)."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from funart.fsio import atomic_write_bytes, atomic_write_text

LOSS_KEYS = ("total", "cls", "mask_focal", "dice", "score", "axis", "cardinal", "origin", "range", "label")


def _clean(value):
    """NaN / inf -> None (valid JSON, an empty CSV cell)."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


def write_curves(history: list[dict], folder: str | Path, plot: bool = True) -> None:
    """curves.csv, curves.json (and, with ``plot``, curves.png) in ``folder`` from per-epoch records."""
    folder = Path(folder)
    records = [{k: _clean(v) for k, v in r.items()} for r in history]
    atomic_write_text(folder / "curves.json", json.dumps(records, indent=1))
    keys: list[str] = []
    for r in records:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    writer.writeheader()
    for r in records:
        writer.writerow({k: "" if r.get(k) is None else r.get(k) for k in keys})
    atomic_write_text(folder / "curves.csv", buf.getvalue())
    if records and plot:
        atomic_write_bytes(folder / "curves.png", plot_curves(records))


def plot_curves(records: list[dict]) -> bytes:
    """PNG bytes: training / validation losses (log scale) and validation metrics per epoch."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [r["epoch"] for r in records]
    fig, (ax_loss, ax_terms, ax_val) = plt.subplots(1, 3, figsize=(16, 4.5))

    def series(key):
        xs = [e for e, r in zip(epochs, records) if r.get(key) is not None]
        ys = [r[key] for r in records if r.get(key) is not None]
        return xs, ys

    for key, style in (("train_total", "-"), ("val_total", "--")):
        xs, ys = series(key)
        if xs:
            ax_loss.plot(xs, ys, style, label=key)
    ax_loss.set_title("total loss (all stages, weighted)")
    for key in LOSS_KEYS[1:]:
        xs, ys = series(f"train_{key}")
        if xs and any(y > 0 for y in ys):
            ax_terms.plot(xs, ys, label=key)
    ax_terms.set_title("train terms (final stage, unweighted)")
    for ax in (ax_loss, ax_terms):
        ax.set_yscale("log")
        ax.set_xlabel("epoch")
    for key in ("val_matched_miou", "val_matched_class_acc", "val_det_recall50", "val_det_precision50"):
        xs, ys = series(key)
        if xs:
            ax_val.plot(xs, ys, marker=".", label=key[4:])
    ax_val.set_ylim(0, 1)
    ax_val.set_xlabel("epoch")
    ax_val.set_title("validation")
    for ax in (ax_loss, ax_terms, ax_val):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()
