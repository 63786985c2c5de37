"""Where the recommender's time goes: the pair decoder's kernels, per chunk of decoder pairs.

One recommendation for 100 particles x 30-node subgraphs evaluates the
decoder's residual blocks on 100 x 30 x 30 = 90,000 pairs, in chunks of
:data:`~tnmjx.recommend.model.PAIRS_PER_CHUNK` pairs (eager) or
:data:`~tnmjx.recommend.model.PAIRS_PER_COMPILED_CHUNK` (compiled).  This
script times the pieces of one eager chunk at each decoder width, thread
count and GEMM precision:

  - ``gemm``: one residual block's ``addmm`` (bias + d W^T), and its GFLOP/s
    (2 x pairs x width^2 flops);
  - ``silu``: the SiLU of a block output (the eager chunk runs it in place;
    timed out of place from a fixed input, see :func:`kernels`);
  - ``residual``: the residual add (float32 stream + block output), likewise;
  - ``cast``: the float32 -> bfloat16 copy of the GEMM operand (bfloat16 only);
  - ``chunk_eager``: the whole eager chunk (first layer, all blocks, the two
    pair sums), :func:`tnmjx.recommend.model._pair_chunk_eager`;
  - ``chunk_compiled``: the same chunk through ``torch.compile`` (inductor),
    where it compiles;

and extrapolates each to the 90,000 pairs of a recommendation (``per_90k_ms``:
per-chunk median x 90,000 / pairs).  The pieces of one configuration run
interleaved (a round = one call of each), medians and interquartile ranges
over ``--reps`` rounds, so background load hits them alike.  Weights are
random: timing does not depend on them.

Usage::

    python benchmarks/bench_gnn_kernels.py [--widths 64,32] [--threads 1,2] [--reps 200]
        [--out benchmarks/results/bench_gnn_kernels.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch
from _common import load_average, write_result

from tnmjx.recommend import EdgeFlowNet, ModelConfig
from tnmjx.recommend.model import (
    _GEMM_DTYPES,
    PAIRS_PER_CHUNK,
    PAIRS_PER_COMPILED_CHUNK,
    _chunk_buffers,
    _compiled_pair_chunk,
    _pair_chunk_eager,
)

ROOT = Path(__file__).resolve().parents[1]
PAIRS_PER_RECOMMENDATION = 100 * 30 * 30
NODES = 30


def _time_interleaved(cases: dict, reps: int) -> dict:
    """Median and IQR (ms) of each zero-argument callable, the callables called in turn ``reps`` times."""
    times = {name: [] for name in cases}
    for fn in cases.values():  # warm-up
        for _ in range(3):
            fn()
    for _ in range(reps):
        for name, fn in cases.items():
            t = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t)
    out = {}
    for name, ts in times.items():
        q25, med, q75 = (float(v) for v in np.quantile(1e3 * np.asarray(ts), [0.25, 0.5, 0.75]))
        out[name] = {"median_ms": med, "q25_ms": q25, "q75_ms": q75}
    return out


def kernels(width: int, precision: str, reps: int, compiled: bool) -> dict:
    """Time the pieces of one chunk at ``width`` and ``precision`` (module doc)."""
    net = EdgeFlowNet(ModelConfig(7, 17, decoder_width=width), torch.Generator().manual_seed(0)).eval()
    gd = _GEMM_DTYPES[precision]
    blocks = [(blk.weight.detach().t().to(gd).contiguous(), blk.bias.detach().to(gd)) for blk in net.dec_blocks]
    subgraphs = max(1, PAIRS_PER_CHUNK // (NODES * NODES))
    rows = subgraphs * NODES * NODES
    g = torch.Generator().manual_seed(1)
    a = torch.randn(subgraphs, NODES, width, generator=g)
    bj = torch.randn(subgraphs, NODES, width, generator=g)
    d, t, lo = _chunk_buffers(rows, width, gd)
    d.copy_(torch.randn(rows, width, generator=g))
    if lo is not None:
        lo.copy_(d)
    wt, bias = blocks[0]
    out = torch.empty(subgraphs, NODES, width)
    operand = d if lo is None else lo
    # SiLU and the residual add read fixed inputs and write a separate buffer: repeated in place, SiLU
    # drives the values towards zero (subnormal floats, far slower) and the add makes them grow
    t_in = torch.randn(rows, width, generator=g).to(gd)
    d_in = d.clone()
    d_out = torch.empty_like(d)
    cases = {
        "gemm": lambda: torch.addmm(bias, operand, wt, out=t),
        "silu": lambda: torch.ops.aten.silu.out(t_in, out=t),
        "residual": lambda: torch.add(d_in, t_in, out=d_out),
    }
    if lo is not None:
        cases["cast"] = lambda: lo.copy_(d_in)
    bufs = (d.clone(), t.clone(), None if lo is None else lo.clone())
    cases["chunk_eager"] = lambda: _pair_chunk_eager(a, bj, blocks, bufs, out)
    result = {"pairs_per_chunk": rows, "n_blocks": len(blocks)}
    if compiled:
        csub = max(1, PAIRS_PER_COMPILED_CHUNK // (NODES * NODES))
        ca = torch.randn(csub, NODES, width, generator=g)
        cb = torch.randn(csub, NODES, width, generator=g)
        fn = _compiled_pair_chunk()
        flat = [x for wb in blocks for x in wb]
        try:
            t0 = time.perf_counter()
            with torch.inference_mode():
                fn(ca, cb, *flat)
            result["compile_s"] = time.perf_counter() - t0
            cases["chunk_compiled"] = lambda: fn(ca, cb, *flat)
            result["pairs_per_compiled_chunk"] = csub * NODES * NODES
        except Exception as exc:  # inductor needs a C++ compiler
            result["compile_error"] = f"{type(exc).__name__}: {exc}"
    with torch.inference_mode():
        timed = _time_interleaved(cases, reps)
    for name, r in timed.items():
        pairs = result.get("pairs_per_compiled_chunk", rows) if name == "chunk_compiled" else rows
        r["per_90k_ms"] = r["median_ms"] * PAIRS_PER_RECOMMENDATION / pairs
    timed["gemm"]["gflops"] = 2.0 * rows * width * width / (timed["gemm"]["median_ms"] * 1e-3) / 1e9
    blocks_ms = len(blocks) * sum(timed[k]["per_90k_ms"] for k in ("gemm", "silu", "residual", "cast") if k in timed)
    result["kernels"] = timed
    result["residual_blocks_per_90k_ms"] = blocks_ms
    result["residual_blocks_share_of_eager_chunk"] = blocks_ms / timed["chunk_eager"]["per_90k_ms"]
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--widths", default="64,32")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--precisions", default="float32,bfloat16")
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--no-compile", action="store_true", help="skip the compiled chunk")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_gnn_kernels.json"))
    args = ap.parse_args()
    import torch._dynamo

    torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, 64)
    out = {"python": platform.python_version(), "torch": torch.__version__, "cpu_count": os.cpu_count(),
           "cpu": platform.processor() or platform.machine(), "reps": args.reps,
           "pairs_per_recommendation": PAIRS_PER_RECOMMENDATION, "load_average_1min_before": load_average(),
           "runs": []}
    for th in (int(v) for v in args.threads.split(",")):
        torch.set_num_threads(th)
        for width in (int(v) for v in args.widths.split(",")):
            for precision in args.precisions.split(","):
                r = kernels(width, precision, args.reps, not args.no_compile)
                r.update(threads=th, decoder_width=width, precision=precision)
                out["runs"].append(r)
                k = r["kernels"]
                line = "  ".join(f"{name} {v['median_ms'] * 1e3:7.1f} us" for name, v in k.items())
                comp = f", compiled {k['chunk_compiled']['per_90k_ms']:.1f}" if "chunk_compiled" in k else ""
                print(f"threads {th} w{width:<3d} {precision:<8s} {line}  gemm {k['gemm']['gflops']:.0f} GFLOP/s  "
                      f"blocks/90k {r['residual_blocks_per_90k_ms']:.1f} ms of eager "
                      f"{k['chunk_eager']['per_90k_ms']:.1f}{comp}", flush=True)
    out["load_average_1min_after"] = load_average()
    write_result(args.out, out)


if __name__ == "__main__":
    main()
