"""The main job's policy step, eager against compiled (and bf16 autocast), at a given batch: the
measurement that retired `--policy.compile_model` (docs/performance.md).

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_compile_step.py --batch 16 [--variants e c eb cb]

One step is the main job's policy (`bench_step_options.main_job_policy`: two frames, no token
LayerNorm, dropout 0.1) forward + Eq. 6 loss, backward and the fused AdamW step on random
`(B, 2, 3, 252, 234)` inputs, 2 threads. Variants: `e` eager fp32, `c` compiled fp32, `eb` / `cb` the
same under bf16 autocast (what `--policy.use_amp=true` gives). The first two steps of each variant are
its warm-up (the compilation, with whatever compiler cache the machine has); then the variants run
round-robin and the table gives medians of forward, backward and optimiser times.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import torch
from bench_step_options import main_job_policy

from lerobot_swinplus import SwinPlusPolicy


def make(compiled: bool, bf16: bool, batch: int) -> Callable[[], tuple[float, float, float]]:
    config = main_job_policy(True).config
    torch.manual_seed(0)
    policy = SwinPlusPolicy(config).train()
    opt = config.get_optimizer_preset().build(policy.parameters())
    # The step's tensor work compiled as one graph, as the retired `--policy.compile_model` did.
    terms = policy.head_terms
    if compiled:
        policy.head_terms = torch.compile(terms, dynamic=False)
    data = {
        "observation.image": torch.randn(batch, 2, 3, 252, 234),
        "action": torch.randint(0, 4, (batch, 1)),
    }

    def step() -> tuple[float, float, float]:
        t0 = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss, _ = policy.forward(data)
        t1 = time.perf_counter()
        loss.backward()
        t2 = time.perf_counter()
        opt.step()
        opt.zero_grad()
        return t1 - t0, t2 - t1, time.perf_counter() - t2

    return step


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--variants", nargs="+", default=["e", "c"], choices=["e", "c", "eb", "cb"])
    parser.add_argument("--repeats", type=int, default=6)
    args = parser.parse_args()
    torch.set_num_threads(2)
    names = {
        "e": "eager fp32",
        "c": "compiled fp32",
        "eb": "eager bf16 autocast",
        "cb": "compiled bf16 autocast",
    }
    steps = {v: make("c" in v, "b" in v, args.batch) for v in args.variants}
    warm = {}
    for v, step in steps.items():
        t0 = time.perf_counter()
        step(), step()
        warm[v] = time.perf_counter() - t0
    times: dict[str, list[tuple[float, float, float]]] = {v: [] for v in steps}
    for _ in range(args.repeats):
        for v, step in steps.items():
            times[v].append(step())
    print(f"batch {args.batch}, 2 threads, {args.repeats} round-robin steps per variant\n")
    print("| variant | forward ms | backward ms | optimiser ms | samples/s | warm-up (2 steps) |")
    print("|---|---|---|---|---|---|")
    for v, rows in times.items():
        f, b, o = (statistics.median(x) * 1e3 for x in zip(*rows, strict=True))
        print(
            f"| {names[v]} | {f:.0f} | {b:.0f} | {o:.0f} | {args.batch / (f + b + o) * 1e3:.0f} | {warm[v]:.0f} s |"
        )


if __name__ == "__main__":
    main()
