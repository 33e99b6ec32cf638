"""`select_action` at batch 1 (bench_inference's whole call) under torch.compile's variants, against eager.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/probe_compile_inference.py [--calls 400] \
        [--variants eager,compile,max-autotune-nc,freezing,freezing+cpp]

Each variant is the swinplus policy of bench_inference with its inference forward replaced by
`torch.compile(model.forward, ...)`: `compile` is `compile_inference` as the policy does it (mode
"default"), `max-autotune-nc` is mode "max-autotune-no-cudagraphs" (inductor's C++ GEMM templates
compete with aten's), `freezing` folds the weights into the graph as constants, `+cpp` adds
inductor's C++ wrapper (no Python between the kernels); the `bf16` variants run the call under bf16
autocast, as lerobot-eval does with `--policy.use_amp=true` (worth it only on bf16 hardware). The
compilation happens in three warm-up calls and is printed. The variants are timed round-robin, call
by call, on one thread, so load drift hits them alike: the ratios to eager are the figures to read
on a loaded machine. Every variant's logits are checked against eager's on the same frames
(`--atol`, 100x for bf16).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from bench_inference import parts, round_robin

# name: (torch.compile's mode or options, None for eager; bf16 autocast)
VARIANTS: dict[str, tuple[dict | str | None, bool]] = {
    "eager": (None, False),
    "compile": ({}, False),
    "max-autotune-nc": ("max-autotune-no-cudagraphs", False),
    "freezing": ({"freezing": True}, False),
    "freezing+cpp": ({"freezing": True, "cpp_wrapper": True}, False),
    "bf16": (None, True),
    "compile+bf16": ({}, True),
    "freezing+bf16": ({"freezing": True}, True),
}


def variant(name: str):
    """(whole call, logits of one frame) for the variant `name`, compiled by its first calls."""
    torch.manual_seed(0)  # the same weights for every variant
    to_tensors, pre, select, post = parts("swinplus")
    policy = select.__self__
    how, bf16 = VARIANTS[name]
    if how is not None:
        policy.config.compile_inference = True
        kwargs = {"mode": how} if isinstance(how, str) else {"options": how}
        policy._compiled["inference"] = torch.compile(policy.model.forward, dynamic=None, **kwargs)

    autocast = torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16)

    def call(obs: dict[str, np.ndarray]) -> torch.Tensor:
        with torch.inference_mode(), autocast:
            return post(select(pre(to_tensors(obs))))

    def logits(obs: dict[str, np.ndarray]) -> torch.Tensor:
        policy.reset()  # no memo: the network runs
        with torch.inference_mode(), autocast:
            return policy.action_logits(pre(to_tensors(obs))).float()

    return call, logits


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--calls", type=int, default=400)
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--atol", type=float, default=1e-4, help="for fp32; bf16 gets 100x")
    args = parser.parse_args()
    names = [v for v in args.variants.split(",") if v]
    if unknown := [v for v in names if v not in VARIANTS]:
        parser.error(f"--variants: unknown {unknown}; choose from {list(VARIANTS)}")
    torch.set_num_threads(1)
    frames = np.random.default_rng(0).integers(0, 256, (64, 1, 210, 160, 3), dtype=np.uint8)
    calls, logits = {}, {}
    for name in names:
        call, logits[name] = variant(name)
        t0 = time.perf_counter()
        for i in range(3):
            call({"pixels": frames[i]})
        print(f"{name}: first 3 calls (the compilation) {time.perf_counter() - t0:.1f} s", flush=True)
        calls[name] = call
    reference = logits[names[0]]({"pixels": frames[0]})
    times, _ = round_robin(calls, frames, args.calls, warmup=20)
    base = float(np.median(times[names[0]]))
    print(f"\n| variant | p50 ms | ratio to {names[0]} | max abs logit difference |")
    print("|---|---|---|---|")
    for name, ts in times.items():
        diff = float((logits[name]({"pixels": frames[0]}) - reference).abs().max())
        atol = args.atol * (100 if VARIANTS[name][1] else 1)
        flag = "" if diff <= atol else f" (over {atol})"
        p50 = float(np.median(ts))
        print(f"| {name} | {1000 * p50:.2f} | {p50 / base:.2f} | {diff:.1e}{flag} |")


if __name__ == "__main__":
    main()
