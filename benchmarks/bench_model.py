"""Benchmark of the part predictor (funart.model): inference time per object, and a training step.

    .venv/bin/python benchmarks/bench_model.py --smoke        # tiny preset, small object, 1 repeat
    .venv/bin/python benchmarks/bench_model.py                # cpu preset (+ paper preset once, CPU)

Per object the stages are timed separately: ``select`` (farthest-point sampling of N surface and
L latent tokens out of all voxels; ``random_select`` is the training-time draw of
``TrainConfig.token_resample``, FPS over a random pool of 4 N rows, for comparison), ``forward`` (the network, batch 1), ``assemble`` (decoding
queries, nearest-token propagation to every voxel, scene-graph assembly) and ``total``
(PartPredictor.predict end to end). Random weights: the time does not depend on their values,
and ``min_score`` is 0 so every query is assembled (the slowest case). ``train_step`` is one
optimiser step (forward, criterion with matching on every stage, backward) at batch 4, also
with dropout 0.1 (``train_step_b4_dropout``).
The seed reports ~10 ms for its decoder head on its GPU (reference only, not measured here).

Prints a table and writes one JSON record per case (name, params, device, median, p90, n, git
sha) to --out (default benchmarks/results/bench_model.json).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from _common import git_sha, timed  # noqa: E402

SEED_HEAD_GPU_MS = 10.0


def record(name: str, params: dict, seconds: list[float], device: str, sha: str) -> dict:
    s = np.asarray(seconds)
    return {"name": name, "params": params, "device": device, "median_s": float(np.median(s)), "p90_s": float(np.percentile(s, 90)),
            "n": int(len(s)), "git_sha": sha}


def bench_preset(preset: str, voxels: int, repeats: int, device, sha: str, train: bool) -> list[dict]:
    import torch

    from funart.geometry import Canonicalization
    from funart.model.assemble import assemble_object
    from funart.model.config import get_preset
    from funart.model.decoding import InferenceConfig, StageArrays, decode_queries
    from funart.model.inference import PartPredictor
    from funart.model.predictor import FunArtPredictor
    from funart.model.tokens import ObjectTokens, collate_tokens, random_token_selection, select_tokens
    from funart.train.synthetic import synthetic_example

    cfg = get_preset(preset)
    ex = synthetic_example(np.random.default_rng(0), "bench", f0_dim=cfg.f0_dim, z_dim=cfg.z_dim, n_points=voxels, n_latent=max(2 * cfg.num_latent_tokens, voxels // 64))
    t = ex.tokens
    tokens = ObjectTokens(t.f0, t.f0_pos, t.z, t.z_pos, canon=Canonicalization(np.array([0.0, 0.0, 0.4]), 1 / 0.8))
    torch.manual_seed(0)
    model = FunArtPredictor(cfg).to(device).eval()
    predictor = PartPredictor(model, device, InferenceConfig(min_score=0.0, min_mask_tokens=1))
    params = {"preset": preset, "voxels": int(tokens.num_surface), "latents": int(tokens.num_latent), "N": cfg.num_surface_tokens,
              "L": cfg.num_latent_tokens, "K": cfg.num_queries, "parameters": model.num_parameters(), "threads": torch.get_num_threads()}
    sel = select_tokens(tokens, cfg.num_surface_tokens, cfg.num_latent_tokens)
    rng = np.random.default_rng(0)  # random_select: the training-time token draw (TrainConfig.token_resample)
    batch = collate_tokens([sel], device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)

    def forward():
        with torch.inference_mode():
            model(batch)
        sync()

    with torch.inference_mode():
        out = model(batch)
    arrays = StageArrays.from_stage(out.final, 0)

    def assemble():
        assemble_object(decode_queries(arrays, predictor.config), sel.f0_pos, tokens.target_pos, tokens.canon, "bench", "object")

    recs = [
        record(f"{preset}/select", params, timed(lambda: select_tokens(tokens, cfg.num_surface_tokens, cfg.num_latent_tokens), repeats, warmup=1), str(device), sha),
        record(f"{preset}/random_select", params, timed(lambda: random_token_selection(tokens, cfg.num_surface_tokens, cfg.num_latent_tokens, rng), repeats, warmup=1), str(device), sha),
        record(f"{preset}/forward", params, timed(forward, repeats, warmup=1), str(device), sha),
        record(f"{preset}/assemble", params, timed(assemble, repeats, warmup=1), str(device), sha),
        record(f"{preset}/total", params, timed(lambda: predictor.predict(tokens, "bench", "object"), repeats, warmup=1), str(device), sha),
    ]
    if train:
        from funart.model.criterion import Criterion
        from funart.train.data import collate, prepare_example

        model.train()
        opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
        crit = Criterion()
        prepared = [prepare_example(ex, cfg)] * 4
        tb, targets = collate(prepared, device)

        def step(model, opt):
            loss = crit(model(tb), targets).total
            opt.zero_grad()
            loss.backward()
            opt.step()
            sync()

        recs.append(record(f"{preset}/train_step_b4", {**params, "batch": 4}, timed(lambda: step(model, opt), repeats, warmup=1), str(device), sha))
        # the same step with dropout 0.1 (on attention outputs and FFNs, as ModelConfig.dropout does)
        import dataclasses

        torch.manual_seed(0)
        dropped = FunArtPredictor(dataclasses.replace(cfg, dropout=0.1)).to(device).train()
        dropped_opt = torch.optim.AdamW(dropped.parameters(), lr=1e-4)
        recs.append(record(f"{preset}/train_step_b4_dropout", {**params, "batch": 4, "dropout": 0.1},
                           timed(lambda: step(dropped, dropped_opt), repeats, warmup=1), str(device), sha))
    return recs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--smoke", action="store_true", help="tiny preset on a 2 000-voxel object, 1 repeat")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per case (default 5; the paper preset runs once)")
    parser.add_argument("--voxels", type=int, default=30_000, help="voxels per object (default 30 000, a cabinet at R = 64)")
    parser.add_argument("--no-paper", action="store_true", help="skip the paper preset")
    parser.add_argument("--device", default="cpu", help="cpu (default), cuda or auto")
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's choice)")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_model.json")
    args = parser.parse_args(argv)

    import torch

    from funart.fsio import atomic_write_text
    from funart.model.config import resolve_device

    device = resolve_device(args.device)
    if args.threads:
        torch.set_num_threads(args.threads)
    load_before = os.getloadavg()[0]
    sha = git_sha()
    if args.smoke:
        recs = bench_preset("tiny", 2000, 1, device, sha, train=True)
    else:
        recs = bench_preset("cpu", args.voxels, args.repeats, device, sha, train=True)
        if not args.no_paper:
            recs += bench_preset("paper", args.voxels, 1, device, sha, train=False)
    print(f"{'case':<24} {'median ms':>10} {'p90 ms':>10} {'n':>3}  params")
    for r in recs:
        p = r["params"]
        print(f"{r['name']:<24} {1e3 * r['median_s']:>10.1f} {1e3 * r['p90_s']:>10.1f} {r['n']:>3}  "
              f"voxels={p['voxels']} N={p['N']} L={p['L']} K={p['K']} params={p['parameters'] / 1e6:.2f}M threads={p['threads']}")
    print(f"{'seed head (GPU, reported)':<24} {SEED_HEAD_GPU_MS:>10.1f} {'':>10} {'':>3}  the seed's own number, on its GPU")
    meta = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(), "torch": torch.__version__,
            "load_avg_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)]}
    print(f"load average (1 min) before / after: {meta['load_avg_1min']} on {os.cpu_count()} CPUs")
    atomic_write_text(args.out, "".join(json.dumps({**r, **meta}) + "\n" for r in recs))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
