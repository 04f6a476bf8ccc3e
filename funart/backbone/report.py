"""One comparison of SC-VAE backbones on a data folder's held-out sets: JSON + markdown tables.

``compare({"v1": "native", "v2": "runs/v2/model"}, data, (64, 128), out)`` runs, per resolution,
the reconstruction evaluation of every held-out group (:func:`funart.backbone.vae_eval.evaluate_folder`),
the linear probes (raw O-Voxel input as the floor, then each backbone's F0) and the FIE token
coverage on pm-val (:mod:`funart.backbone.probe`), and writes ``out/report.json`` and
``out/report.md``. It is what ``funart backbone compare`` prints.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

from funart.fsio import atomic_write_text

log = logging.getLogger(__name__)

GROUP_TITLES = {"procgen": "procedural, closed, upright", "procgen_posed": "procedural, posed + yawed",
                "pm_val": "pm-val GT objects", "pm_val_scan": "pm-val virtual scans", "all": "all held-out"}
EVAL_TITLES = {"pm_val": "pm-val GT", "pm_val_scan": "pm-val scans"}


def probe_report(data_dir, resolution: int, backbones: dict[str, str], cache_dir=None) -> dict[str, Any]:
    """Linear probes (raw + every backbone's F0) and FIE token coverage at ``resolution``."""
    from funart.backbone.probe import PROBE_EVAL_GROUPS, PROBE_TRAIN_GROUPS, fie_token_coverage, labelled_items, run_probe

    train = labelled_items(data_dir, resolution, PROBE_TRAIN_GROUPS)
    evals = {g: labelled_items(data_dir, resolution, (g,)) for g in PROBE_EVAL_GROUPS}
    probe = run_probe(train, evals, {"raw": "raw", **backbones}, cache_dir=cache_dir)
    coverage = {label: {g: fie_token_coverage(objs, spec, cache_dir=cache_dir) for g, objs in evals.items()}
                for label, spec in backbones.items()}
    return {"resolution": resolution, "train_objects": len(train), "eval_objects": {g: len(v) for g, v in evals.items()},
            "probe": probe, "coverage": coverage}


def compare(backbones: dict[str, str], data_dir, resolutions: tuple[int, ...], out_dir, cache_dir=None,
            predicted_structure: bool = False) -> str:
    """Run everything (see the module docstring); returns the markdown. ``predicted_structure``:
    also decode from Z alone (voxel IoU of the predicted structure; slow for a weak structure head)."""
    import torch

    from funart.backbone.features import load_backbone
    from funart.backbone.vae_eval import evaluate_folder

    torch.set_num_threads(1)
    out = Path(out_dir)
    report: dict[str, Any] = {"data": str(data_dir), "backbones": {}, "reconstruction": {}, "probes": {}}
    for label, spec in backbones.items():
        bb = load_backbone(spec, device="cpu")
        report["backbones"][label] = {"spec": spec, "id": bb.backbone_id, "downsample": bb.downsample, "f0_channels": bb.f0_channels,
                                      "parameters": bb.encoder.num_parameters() + bb.decoder.num_parameters()}
        for R in resolutions:
            t = time.perf_counter()
            report["reconstruction"].setdefault(str(R), {})[label] = evaluate_folder(bb, data_dir, R, predicted_structure=predicted_structure)
            log.info("reconstruction %s R%d: %.0f s", label, R, time.perf_counter() - t)
            _save(out, report)
    for R in resolutions:
        t = time.perf_counter()
        report["probes"][str(R)] = probe_report(data_dir, R, backbones, cache_dir)
        log.info("probes R%d: %.0f s", R, time.perf_counter() - t)
        _save(out, report)
    md = markdown(report)
    atomic_write_text(out / "report.md", md)
    return md


def _save(out: Path, report: dict) -> None:
    atomic_write_text(out / "report.json", json.dumps(report, indent=1, sort_keys=True) + "\n")


def _f(v: float, d: int = 3) -> str:
    return "n/a" if v is None or v != v else f"{v:.{d}f}"


def markdown(report: dict[str, Any]) -> str:
    """The report's tables (reconstruction, probes, coverage) as markdown."""
    lines = ["# SC-VAE backbone comparison", "", f"Data: `{report['data']}`.", ""]
    for label, b in report["backbones"].items():
        lines.append(f"- **{label}**: `{b['spec']}`, {b['parameters'] / 1e6:.2f} M params, Z at R/{b['downsample']}, "
                     f"F0 {b['f0_channels']} ch, id `{b['id'][:12]}`")
    for R, per in report["reconstruction"].items():
        lines += ["", f"## Reconstruction, R = {R} (through the encoder's structure; vertex errors in voxels)", "",
                  "| held-out set | backbone | objects | flag F1 | F1 all-True | vertex err. | cell-centre | ratio | subdiv. acc. | IoU from Z |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        groups = [g for g in GROUP_TITLES if any(g in m for m in per.values())]
        for g in groups:
            for label, m in per.items():
                if g not in m:
                    continue
                r = m[g]
                v, c = r["vertex_euclid_voxels"], r["vertex_baseline_centre_euclid_voxels"]
                iou = r.get("predicted_structure", {}).get("iou")
                lines.append(f"| {GROUP_TITLES[g]} | {label} | {r['objects']} | {_f(r['flags']['f1'])} | "
                             f"{_f(r['flags_baseline_all_true']['f1'])} | {_f(v)} | {_f(c)} | {_f(v / c if c else None, 2)} | "
                             f"{_f(r['subdivision']['accuracy'])} | {_f(iou)} |")
    for R, pr in report["probes"].items():
        evals = list(pr["eval_objects"])
        lines += ["", f"## Linear probes, R = {R} (AP / ROC AUC on pm-val voxels; trained on {pr['train_objects']} "
                  "PartNet-Mobility training objects and scans)", ""]
        head = "| features | ch | " + " | ".join(f"{t} {EVAL_TITLES.get(e, e)} AP / AUC" for t in ("movable", "FIE") for e in evals) + " |"
        lines += [head, "|" + "---|" * (2 + 2 * len(evals))]
        for label, res in pr["probe"].items():
            cells = [f"{_f(res[t][e]['ap'])} / {_f(res[t][e]['auc'])}" for t in ("movable", "fie") for e in evals]
            lines.append(f"| {label} | {res['channels']} | " + " | ".join(cells) + " |")
        first = next(iter(pr["probe"].values()))
        rates = ", ".join(f"{t} {EVAL_TITLES.get(e, e)} {first[t][e]['positive_rate']:.3f}" for t in ("movable", "fie") for e in evals)
        lines += ["", f"Positive rates (AP of a random score): {rates}. Objects: {pr['eval_objects']}.", "",
                  f"### FIE token coverage, R = {R}: share of FIEs with >= 3 tokens (>= 1 in brackets)", ""]
        budgets = list(dict.fromkeys(k for cov in pr["coverage"].values() for c in cov.values() for k in c["table"]))
        lines += ["| backbone | set | FIEs | " + " | ".join(budgets) + " | Z tokens / object (median) |",
                  "|" + "---|" * (4 + len(budgets))]
        for label, cov in pr["coverage"].items():
            for e, c in cov.items():
                t = c["table"]
                n = next(iter(t.values()))["fies"] if t else 0
                cells = [f"{t[b]['frac_ge3']:.2f} ({t[b]['frac_ge1']:.2f})" if b in t else "" for b in budgets]
                lines.append(f"| {label} | {EVAL_TITLES.get(e, e)} | {n} | " + " | ".join(cells) + f" | {c['z_tokens_per_object_median']:.0f} |")
    return "\n".join(lines) + "\n"
