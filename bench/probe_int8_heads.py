"""Where `int8_heads` saves time at batch 1, and where it does not: the heads' first layers in situ.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/probe_int8_heads.py [--calls 300] [--threads 1]

A micro-probe of the six `[8064 -> 128]` layers alone gave 2.7 ms in fp32 against 0.36 ms as int8,
yet bench_inference's whole call gained only ~0.7 ms (docs/performance.md). This probe times the
whole call (bench_inference's `pipeline`) of `swinplus`, `swinplus+int8`, `swinplus+compile` and
`swinplus+compile+int8`, round-robin call by call, then profiles each (torch.profiler, self CPU
time per operator, per call): the heads' layers are `aten::addmm` / `aten::mm` on `[1, 8064]` inputs
in fp32 and `swinplus::int8_weight_mm` in int8, so the table shows what they cost inside the call and
what the rest costs around them.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
import torch
from bench_inference import pipeline, round_robin
from torch.profiler import ProfilerActivity, profile

VARIANTS = ("swinplus", "swinplus+int8", "swinplus+compile", "swinplus+compile+int8")
HEAD_IN = 8064  # every head's flattened input: 252 tokens x 32 (stage 1) or 63 x 128 (stage 2)


def op_table(call, frames: np.ndarray, calls: int) -> tuple[dict[str, float], float]:
    """Self CPU ms per call of each operator (the heads' first layers under their own names), and the
    profiled total per call."""
    for i in range(5):
        call({"pixels": frames[i % len(frames)]})
    with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
        for i in range(calls):
            call({"pixels": frames[i % len(frames)]})
    ms: dict[str, float] = defaultdict(float)
    for e in prof.key_averages(group_by_input_shape=True):
        name = e.key
        shapes = e.input_shapes or []
        if name in ("aten::addmm", "aten::mm") and any(HEAD_IN in (s or [])[-1:] for s in shapes if s):
            name = f"{name} (heads, [1, {HEAD_IN}] x W)"
        ms[name] += e.self_cpu_time_total / 1000 / calls
    return dict(ms), sum(ms.values())


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    frames = np.random.default_rng(0).integers(0, 256, (64, 1, 210, 160, 3), dtype=np.uint8)
    calls = {v: pipeline(v) for v in VARIANTS}
    times, _ = round_robin(calls, frames, args.calls, warmup=50)
    print(f"{args.threads} thread(s), {args.calls} calls each, round-robin\n")
    print("| variant | p50 ms |")
    print("|---|---|")
    for v, ts in times.items():
        print(f"| {v} | {1000 * np.median(ts):.2f} |")
    tables = {v: op_table(call, frames, max(50, args.calls // 3)) for v, call in calls.items()}
    names = sorted(
        {n for t, _ in tables.values() for n in t},
        key=lambda n: -max(t.get(n, 0) for t, _ in tables.values()),
    )
    print("\ntorch.profiler, self CPU ms per call (operators above 0.05 ms in any variant)\n")
    print("| operator | " + " | ".join(VARIANTS) + " |")
    print("|---" * (len(VARIANTS) + 1) + "|")
    for n in names:
        row = [tables[v][0].get(n, 0.0) for v in VARIANTS]
        if max(row) >= 0.05:
            print(f"| {n} | " + " | ".join(f"{x:.2f}" for x in row) + " |")
    print("| total profiled | " + " | ".join(f"{tables[v][1]:.2f}" for v in VARIANTS) + " |")


if __name__ == "__main__":
    main()
