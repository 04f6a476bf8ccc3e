"""``funart train export`` and ``funart train summary``: a trained run -> the shipped weights
file (fp16 tensors: half the size; they load into the fp32 model) and its training record."""

from __future__ import annotations

import collections
import hashlib
import json
import shutil
from pathlib import Path

from funart.train.evaluate import headline, json_default


def export_weights(src: Path, dst: Path, extra: dict[str, str]) -> Path:
    """Copy a weights file (funart.model.checkpoint format) with fp16 tensors and extra metadata."""
    import torch
    from safetensors.torch import save

    from funart.fsio import atomic_write_bytes
    from funart.model.checkpoint import read_safetensors

    tensors, metadata = read_safetensors(src)
    half = {k: v.to(torch.float16).contiguous() if v.is_floating_point() else v for k, v in tensors.items()}
    atomic_write_bytes(dst, save(half, metadata={**metadata, **extra, "dtype": "float16"}))
    return dst


def export_run(recipe, src: Path, dst: Path) -> str:
    """The shipped weights file from a run's fp32 weights, stamped with the backbone it needs."""
    from funart.backbone import load_backbone
    from funart.model.checkpoint import load_weights

    bb = load_backbone(recipe.backbone, device="cpu")
    extra = {"backbone_id": bb.backbone_id, "backbone_source": str(recipe.backbone), "resolution": str(recipe.resolution),
             "trained_from": str(src), "sha256_fp32": hashlib.sha256(Path(src).read_bytes()).hexdigest()}
    out = export_weights(Path(src), dst, extra)
    model = load_weights(out, recipe.preset)
    return f"{out}: {out.stat().st_size / 1e6:.2f} MB, {model.num_parameters()} parameters, backbone {bb.backbone_id[:12]}"


def summary(recipe, work: Path, run: str, dst: Path) -> dict:
    """``dst``/training.json (+ curves.png) from the run folder and the eval / coverage JSON."""
    from funart.provenance import git_sha

    run_dir = work / run
    metas = [json.loads(p.read_text()) for p in sorted((work / "ovox").glob("*.meta.json"))]
    counts = collections.Counter(f"{m['split']}/{m['source']}/{m['category']}" for m in metas if "failed" not in m)
    config = json.loads((run_dir / "config.json").read_text())
    state = json.loads((run_dir / "checkpoints" / "last" / "state.json").read_text())
    history = state["history"]
    out = {
        "git_sha": git_sha(), "recipe": str(recipe.path), "resolution": recipe.resolution, "label_distance_voxels": recipe.label_distance_voxels,
        "data": {"counts": dict(sorted(counts.items())), "failed": [m["name"] for m in metas if "failed" in m], "sources": recipe.raw.get("data", {}).get("sources")},
        "backbone": json.loads((work / "examples" / "backbone.json").read_text()) if (work / "examples" / "backbone.json").is_file() else None,
        "config": config, "epochs_done": len(history), "global_step": state["global_step"],
        "train_wall_s": float(sum(h.get("epoch_s", 0.0) for h in history)), "best_val": state.get("best_val"),
        "history": history,
    }
    for name in ("eval", "coverage"):
        path = work / f"{name}.json"
        if path.is_file():
            data = json.loads(path.read_text())
            out[name] = {k: headline(v["report"]) for k, v in data.items()} if name == "eval" else data["table"]
    dst.mkdir(parents=True, exist_ok=True)
    (dst / "training.json").write_text(json.dumps(out, indent=1, default=json_default) + "\n")
    if (run_dir / "curves.png").is_file():
        shutil.copyfile(run_dir / "curves.png", dst / "curves.png")
    return out
