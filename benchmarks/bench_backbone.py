"""Benchmark of funart.backbone: sparse conv backends, native SC-VAE encode+decode per object,
and the official TRELLIS.2 architecture (random weights) on a small object, on CPU.

    .venv/bin/python benchmarks/bench_backbone.py --smoke        # small sizes, 1 repeat, no official model
    .venv/bin/python benchmarks/bench_backbone.py --repeats 5    # the full table

Cases:
- conv/<backend>/<threads>t/c<C>: one submanifold 3x3x3 conv C -> C on a box shell at R=128
  (~45 k voxels) - forward for torch gather-GEMM and spconv, forward+backward for torch.
  spconv's CPU path always runs one thread (it is not thread safe), so "spconv/2t" is spconv
  called from a 2-thread process.
- neighbour_map: building the 27-offset map of that shell.
- native/R<R>/encode+decode: encode + decode (F0 through the encoder's structure) of a procedural
  cabinet converted at R, with the installed native v1 weights (random ones when absent: same
  cost); native-v2/...: the v2 architecture (funart.backbone.native, random weights).
  Peak memory = peak RSS during the call (Linux VmHWM, reset after setup) minus the RSS with the
  model and the input loaded: the activations; the fp32 weights are listed apart. ``cpu_s`` is
  the process CPU time of a call (median): on the shared machine it is steadier than wall time.
- native*/R<R>/train_step: one training step of that architecture (forward, losses, backward,
  AdamW), one thread, the cost that sizes a CPU training run.
- official/R<R>: encode + decode with the official widths (64..1024, 0/4/8/16/4 blocks; random
  fp32 weights, ~3.3 GB) on a sphere at R (what a CPU can afford; the official model is a GPU
  path, and no GPU is lent to this project: it has not been timed on CUDA).

Prints a table and writes one JSON record per case (name, params, device, median_s, p90_s, n,
git sha, extras) to --out (default benchmarks/results/bench_backbone.json).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from _common import git_sha, timed  # noqa: E402

# one untimed warm-up call; a case stops early after 20 s (a pathologically slow case keeps its first times)
TIMING = dict(warmup=1, budget_s=20.0)


def record(name: str, params: dict, seconds: list[float], sha: str, **extra) -> dict:
    s = np.asarray(seconds)
    return {"name": name, "params": params, "device": "cpu", "median_s": float(np.median(s)),
            "p90_s": float(np.percentile(s, 90)), "n": int(len(s)), "git_sha": sha, **extra}


def box_shell(R: int):
    import torch

    g = torch.arange(R)
    X, Y, Z = torch.meshgrid(g, g, g, indexing="ij")
    lo, hi = R // 6, R - 1 - R // 6
    inside = (X >= lo) & (X <= hi) & (Y >= lo) & (Y <= hi) & (Z >= lo) & (Z <= hi)
    inner = (X > lo) & (X < hi) & (Y > lo) & (Y < hi) & (Z > lo) & (Z < hi)
    c = torch.nonzero(inside & ~inner)
    return torch.cat([torch.zeros(len(c), 1, dtype=torch.long), c], 1)


def conv_cases(smoke: bool, repeats: int, sha: str) -> list[dict]:
    import torch

    from funart.backbone.conv import spconv_available, submanifold_conv3d
    from funart.backbone.sparse import SparseVoxelTensor, build_neighbour_map

    R = 64 if smoke else 128
    coords = box_shell(R)
    n = len(coords)
    out = [record("neighbour_map", {"R": R, "voxels": n}, timed(lambda: build_neighbour_map(coords, (R,) * 3), repeats, **TIMING), sha)]
    channels = (16,) if smoke else (16, 32, 64)
    for threads in (1, 2):
        torch.set_num_threads(threads)
        for c in channels:
            x = SparseVoxelTensor(coords, torch.randn(n, c), (R,) * 3, 1)
            w = torch.randn(c, 3, 3, 3, c) * 0.05
            b = torch.zeros(c)
            params = {"R": R, "voxels": n, "channels": c, "threads": threads}
            backends = ["torch"] + (["spconv"] if spconv_available() else [])
            for be in backends:
                with torch.no_grad():
                    out.append(record(f"conv/{be}/{threads}t/c{c}/fwd", params,
                                      timed(lambda: submanifold_conv3d(x, w, b, backend=be), repeats, **TIMING), sha))
            xf, wp, bp = x.feats.clone().requires_grad_(), w.clone().requires_grad_(), b.clone().requires_grad_()

            def fwd_bwd():
                o = submanifold_conv3d(x.replace(xf), wp, bp, backend="torch")
                o.feats.square().sum().backward()

            out.append(record(f"conv/torch/{threads}t/c{c}/fwd+bwd", params, timed(fwd_bwd, repeats, **TIMING), sha))
    torch.set_num_threads(1)
    return out


def _status_mb(field: str) -> float:
    """VmRSS / VmHWM of this process from /proc (Linux), MiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def _reset_peak() -> None:
    """Reset the peak-RSS mark (VmHWM) so it measures only what follows (Linux clear_refs 5)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def _model_case(kind: str, R: int, mode: str, repeats: int, q) -> None:
    """Child process: build the model, time encode+decode (or one training step), report peak
    RSS over the baseline and the process CPU time per call (wall time is noisy on a shared CPU)."""
    import torch

    torch.set_num_threads(1)
    from funart.backbone.features import backbone_from_modules, load_backbone
    from funart.backbone.native import get_architecture
    from funart.backbone.scvae import build_decoder, build_encoder, official_decoder_config, official_encoder_config
    from funart.backbone.train_vae import LossWeights, model_input, reconstruction_losses

    if kind.startswith("native"):
        from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel
        from funart.procgen import generate_object

        ov = mesh_to_ovoxel(generate_object("base_cabinet", 0).mesh_at(), config=MeshToOVoxelConfig(resolution=R))
        name = "v1" if kind == "native" else kind.split("-", 1)[1]
        arch = get_architecture(name)
        bb, weights = None, "random"
        if name == "v1" and mode == "infer":
            try:
                bb, weights = load_backbone("native", device="cpu"), "assets/native_scvae"
            except Exception:
                bb = None
        if bb is None:
            torch.manual_seed(0)
            bb = backbone_from_modules(build_encoder(arch.encoder_config()), build_decoder(arch.decoder_config(R)))
    else:
        import trimesh

        from funart.geometry import Canonicalization
        from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel

        ov = mesh_to_ovoxel(trimesh.creation.icosphere(3, radius=0.4), canonical=Canonicalization(np.zeros(3), 1.0),
                            config=MeshToOVoxelConfig(resolution=R))
        torch.manual_seed(0)
        enc, dec = build_encoder(official_encoder_config()), build_decoder(official_decoder_config(R))
        bb = backbone_from_modules(enc, dec, "random official widths")
        weights = "random"
    cpu: list[float] = []

    if mode == "infer":
        def call():
            with torch.no_grad():
                x = model_input([ov])
                e = bb.encoder(x)
                d = bb.decoder(e.z)
                assert d.f0.shape[0] == len(ov.coords)
    else:  # one training step: forward, losses, backward, AdamW
        bb.encoder.train()
        bb.decoder.train()
        params = list(bb.encoder.parameters()) + list(bb.decoder.parameters())
        opt = torch.optim.AdamW(params, lr=1e-4)
        v = torch.from_numpy(np.array(ov.vertices, np.float32))
        fl = torch.from_numpy(np.array(ov.flags, bool))

        def call():
            x = model_input([ov])
            e = bb.encoder(x, sample_posterior=True)
            d = bb.decoder(e.z)
            loss = reconstruction_losses(e, d, v, fl, LossWeights())["loss"]
            opt.zero_grad()
            loss.backward()
            opt.step()

    def run():
        c0 = time.process_time()
        call()
        cpu.append(time.process_time() - c0)

    import gc

    gc.collect()
    base = _status_mb("VmRSS")  # after the model (weights) and the input exist
    _reset_peak()
    secs = timed(run, repeats, **TIMING)
    q.put({"seconds": secs, "cpu_s": float(np.median(cpu[-len(secs):])), "voxels": int(len(ov.coords)),
           "peak_rss_mb": _status_mb("VmHWM"), "base_rss_mb": base,
           "weights_mb": sum(p.numel() * p.element_size() for m in (bb.encoder, bb.decoder) for p in m.parameters()) / 2**20,
           "params_m": (bb.encoder.num_parameters() + bb.decoder.num_parameters()) / 1e6, "weights": weights})


def model_cases(smoke: bool, repeats: int, sha: str, official: bool) -> list[dict]:
    """encode+decode of v1 (shipped weights) and v2 (random weights: same cost), one training step
    of each, at R = 64 and 128; the official widths at R = 64 (CPU only: no GPU is lent here)."""
    ctx = mp.get_context("spawn")
    if smoke:
        cases = [("native", 32, "infer"), ("native-v2", 32, "train")]
    else:
        cases = [(k, R, m) for m in ("infer", "train") for k in ("native", "native-v2") for R in (64, 128)]
    if official and not smoke:
        cases.append(("official", 64, "infer"))
    out = []
    for kind, R, mode in cases:
        q = ctx.Queue()
        p = ctx.Process(target=_model_case, args=(kind, R, mode, 1 if kind == "official" else repeats, q))
        p.start()
        res = q.get()
        p.join()
        label = "encode+decode" if mode == "infer" else "train_step"
        out.append(record(f"{kind}/R{R}/{label}", {"R": R, "voxels": res["voxels"], "threads": 1,
                                                 "weights": res["weights"], "params_m": round(res["params_m"], 2)},
                          res["seconds"], sha, peak_mem_mb=round(res["peak_rss_mb"] - res["base_rss_mb"], 1),
                          weights_mem_mb=round(res["weights_mb"], 1), cpu_s=round(res["cpu_s"], 3)))
    return out


def official_layout_case(sha: str) -> dict:
    from funart.backbone.official import official_key_report
    from funart.backbone.scvae import official_decoder_config, official_encoder_config

    t0 = time.perf_counter()
    rep = official_key_report(official_encoder_config(), official_decoder_config())
    dt = time.perf_counter() - t0
    return record("official/key_report(meta)", {"encoder_tensors": rep["encoder"]["tensors"],
                                                "decoder_tensors": rep["decoder"]["tensors"],
                                                "encoder_params_m": round(rep["encoder"]["parameters"] / 1e6, 2),
                                                "decoder_params_m": round(rep["decoder"]["parameters"] / 1e6, 2)}, [dt], sha)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--smoke", action="store_true", help="tiny sizes, 1 repeat, no official model")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-official", action="store_true", help="skip the official-widths model run (~3.3 GB RAM)")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "bench_backbone.json")
    args = ap.parse_args()
    repeats = 1 if args.smoke else args.repeats
    sha = git_sha()
    import torch

    torch.set_num_threads(1)
    records = [official_layout_case(sha)]
    records += conv_cases(args.smoke, repeats, sha)
    records += model_cases(args.smoke, repeats, sha, official=not args.no_official)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(json.dumps(r, sort_keys=True) for r in records) + "\n")
    print(f"{'case':40s} {'median s':>10s} {'p90 s':>10s}  params")
    for r in records:
        extra = f" cpu_s={r['cpu_s']} peak_mem_mb={r['peak_mem_mb']} weights_mb={r['weights_mem_mb']}" if "peak_mem_mb" in r else ""
        print(f"{r['name']:40s} {r['median_s']:10.4f} {r['p90_s']:10.4f}  {json.dumps(r['params'], sort_keys=True)}{extra}")
    fwd = {r["name"]: r["median_s"] for r in records}
    for t in (1, 2):
        for c in (16, 32, 64):
            a, b = fwd.get(f"conv/torch/{t}t/c{c}/fwd"), fwd.get(f"conv/spconv/{t}t/c{c}/fwd")
            if a and b:
                print(f"ratio torch/spconv forward, {t} thread(s), C={c}: {a / b:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
