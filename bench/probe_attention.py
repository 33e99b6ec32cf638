"""Window attention of the main job's policy, piece by piece: aten's softmax against `window_softmax`,
and SDPA against the explicit matmuls, with and without autograd.

    .venv/bin/python bench/probe_attention.py [--batches 30 1] [--threads 2 1] [--calls 200]

The shapes are the default policy's (Table 3 grid and dims, window 3): stage 1 `(B, 30, 9, 32)`
windows with 4 heads, stage 2 `(B, 9, 9, 128)` with 4 heads, each with its shift mask. Variants of
one row are timed round-robin, call by call; the figures are medians in ms per call. `autograd`
is one forward and backward of the attention module.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import torch

from lerobot_swinplus.policy.backbone_swinplus import WindowAttention
from lerobot_swinplus.policy.swin_ops import build_attention_mask, window_softmax

# (name, grid of tokens, dim, heads): the default policy's two stages.
STAGES = (("stage 1", (14, 18), 32, 4), ("stage 2", (7, 9), 128, 4))
WINDOW = 3


def medians(fns: dict[str, Callable[[], object]], calls: int) -> dict[str, float]:
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(10):
        for fn in fns.values():
            fn()
    for _ in range(calls):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {k: 1000 * statistics.median(v) for k, v in times.items()}


def attention_calls(attn: WindowAttention, x: torch.Tensor, mask: torch.Tensor) -> dict[str, Callable]:
    def run(fused: bool, grad: bool) -> Callable[[], object]:
        def call() -> object:
            attn.fused = fused
            with torch.set_grad_enabled(grad):
                y = attn(x.requires_grad_(grad), mask)
                if grad:
                    y.sum().backward()
            return y

        return call

    return {
        "SDPA": run(True, False),
        "explicit": run(False, False),
        "SDPA autograd": run(True, True),
        "explicit autograd": run(False, True),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batches", type=int, nargs="+", default=[30, 1])
    ap.add_argument("--threads", type=int, nargs="+", default=[2, 1])
    ap.add_argument("--calls", type=int, default=200)
    args = ap.parse_args()
    torch.manual_seed(0)
    print(
        "| threads | batch | stage | softmax | window_softmax | SDPA | explicit | SDPA autograd | explicit autograd |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for threads in args.threads:
        torch.set_num_threads(threads)
        for batch in args.batches:
            for name, (h, w), dim, heads in STAGES:
                mask = build_attention_mask(h, w, WINDOW, 1)
                nw, n = mask.shape[0], WINDOW * WINDOW
                attn = WindowAttention(dim, heads, WINDOW)
                x = torch.randn(batch, nw, n, dim)
                scores = torch.randn(batch, nw, heads, n, n) * 3
                with torch.no_grad():
                    err = (window_softmax(scores) - scores.softmax(-1)).abs().max().item()
                    soft = medians(
                        {
                            "softmax": lambda s=scores: s.softmax(-1),
                            "window": lambda s=scores: window_softmax(s),
                        },
                        args.calls,
                    )
                att = medians(attention_calls(attn, x, mask), args.calls // 4)
                cells = [soft["softmax"], soft["window"], *att.values()]
                print(f"| {threads} | {batch} | {name} | " + " | ".join(f"{c:.3f}" for c in cells) + " |")
                assert err < 1e-5, err
    print("\nms per call, medians; window_softmax's largest difference from softmax stayed below 1e-5")


if __name__ == "__main__":
    main()
