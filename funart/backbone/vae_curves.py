"""Training curves of the native SC-VAE: rows as CSV + JSON (``funart.train.curves``), and one PNG.

Rows are dicts with a ``step``; a resumed run keeps the rows of the steps before its checkpoint
(:func:`read_rows`) so the curves never hold a step twice.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from funart.fsio import atomic_write_bytes


def write_rows(folder: Path, rows: list[dict]) -> None:
    """``folder/curves.csv`` and ``folder/curves.json`` (the predictor's curve writer, without its plot)."""
    from funart.train.curves import write_curves

    write_curves(rows, folder, plot=False)


def read_rows(path: Path, upto_step: int) -> list[dict]:
    """Rows of ``path`` (JSON) with step < ``upto_step`` (``[]`` when the file does not exist)."""
    if not path.is_file():
        return []
    return [r for r in json.loads(path.read_text()) if r["step"] < upto_step]


def _smooth(v: np.ndarray, window: int) -> np.ndarray:
    k = max(1, min(window, len(v)))
    return np.convolve(v, np.ones(k) / k, mode="valid")


def plot_curves(rows: list[dict], path: Path, eval_rows: list[dict] | None = None, window: int = 25) -> None:
    """PNG: the loss terms (running mean over ``window`` logged points, split by resolution when
    there are several), the learning rate, and the held-out curves when given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return
    panels = 3 if eval_rows else 2
    fig, axes = plt.subplots(1, panels, figsize=(5.5 * panels, 4))
    resolutions = sorted({r.get("resolution", 0) for r in rows})
    for res in resolutions:
        sub = [r for r in rows if r.get("resolution", 0) == res]
        steps = np.array([r["step"] for r in sub])
        for key in ("loss", "vertex_l1", "flag_bce", "subdiv_bce"):
            v = np.array([r[key] for r in sub], dtype=np.float64)
            s = _smooth(v, window)
            label = key if len(resolutions) == 1 else f"{key} R{res}"
            axes[0].plot(steps[len(steps) - len(s):], s, label=label, linestyle="-" if res == resolutions[0] else "--")
    axes[0].set_yscale("log")
    axes[0].set_xlabel("step")
    axes[0].set_title(f"training losses (running mean of {window})")
    axes[0].legend(fontsize=7)
    axes[1].plot([r["step"] for r in rows], [r["lr"] for r in rows])
    axes[1].set_xlabel("step")
    axes[1].set_title("learning rate")
    if eval_rows:
        steps = [r["step"] for r in eval_rows]
        ax = axes[2]
        ax.plot(steps, [r["vertex_euclid"] for r in eval_rows], label="vertex error (voxels)")
        ax.plot(steps, [r["vertex_centre_euclid"] for r in eval_rows], label="cell-centre baseline", linestyle=":")
        ax.plot(steps, [1 - r["flag_f1"] for r in eval_rows], label="1 - flag F1")
        ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.set_title("held-out subset")
        ax.legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
