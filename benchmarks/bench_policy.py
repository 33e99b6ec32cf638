"""swinplus speed on this machine: training step throughput, select_action latency, FLOPs vs matmul peak.

    HF_HUB_OFFLINE=1 .venv/bin/python benchmarks/bench_policy.py [--batch-sizes 16 64] [--calls 1000]

Prints a Markdown table. Everything is measured in one run, medians over repeats.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch
from lerobot.configs import FeatureType, PolicyFeature
from torch.utils.flop_counter import FlopCounterMode

from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy
from lerobot_swinplus.processor_swinplus import SwinPlusPreprocessorStep


def make_policy() -> SwinPlusPolicy:
    cfg = SwinPlusConfig(
        device="cpu",
        action_names=["UP", "RIGHT", "LEFT", "DOWN"],
        input_features={"observation.image": PolicyFeature(FeatureType.VISUAL, (3, 210, 160))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (1,))},
    )
    return SwinPlusPolicy(cfg)


def train_throughput(policy: SwinPlusPolicy, batch: int, steps: int) -> tuple[float, float]:
    """(samples/s, FLOPs per sample) of forward + backward + AdamW on preprocessed inputs."""
    policy.train()
    opt = torch.optim.AdamW(policy.parameters(), lr=3e-4)
    data = {"observation.image": torch.randn(batch, 3, 252, 234), "action": torch.randint(0, 4, (batch,))}

    def step() -> None:
        loss, _ = policy.forward(data)
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)

    with FlopCounterMode(display=False) as counter:
        step()
    flops = counter.get_total_flops() / batch
    for _ in range(2):
        step()
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        step()
        times.append(time.perf_counter() - t)
    return batch / float(np.median(times)), flops


def inference_latency(policy: SwinPlusPolicy, calls: int) -> tuple[float, float]:
    """(p50, p99) ms of preprocessor step + select_action at batch 1 on a raw 210x160 frame."""
    policy.eval()
    step = SwinPlusPreprocessorStep(
        background=torch.rand(3, 210, 160), mean=torch.zeros(3), std=torch.ones(3)
    )
    frame = torch.rand(1, 3, 210, 160)
    times = []
    for i in range(calls + 50):
        t = time.perf_counter()
        policy.select_action(step.observation({"observation.image": frame}))
        if i >= 50:
            times.append(time.perf_counter() - t)
    ms = np.asarray(times) * 1000
    return float(np.percentile(ms, 50)), float(np.percentile(ms, 99))


def matmul_peak(n: int = 2048, repeats: int = 10) -> float:
    """FLOP/s of a large float32 `torch.mm` (the machine's practical peak)."""
    a, b = torch.randn(n, n), torch.randn(n, n)
    torch.mm(a, b)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        torch.mm(a, b)
        times.append(time.perf_counter() - t)
    return 2 * n**3 / float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--calls", type=int, default=1000)
    args = parser.parse_args()
    torch.manual_seed(0)
    policy = make_policy()
    peak = matmul_peak()
    print(f"machine: {platform.machine()}, torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"matmul peak (2048^3 float32 torch.mm): {peak / 1e9:.1f} GFLOP/s\n")
    print("| measure | value |")
    print("|---|---|")
    for b in args.batch_sizes:
        sps, flops = train_throughput(policy, b, args.steps)
        achieved = sps * flops
        print(
            f"| training, batch {b} | {sps:.1f} samples/s, {flops / 1e9:.2f} GFLOP/sample, "
            f"{achieved / 1e9:.1f} GFLOP/s = {achieved / peak:.0%} of matmul peak |"
        )
    for threads in (torch.get_num_threads(), 1):
        torch.set_num_threads(threads)
        p50, p99 = inference_latency(policy, args.calls)
        print(
            f"| select_action + preprocessor, batch 1, {threads} thread(s), {args.calls} calls | "
            f"p50 {p50:.2f} ms, p99 {p99:.2f} ms |"
        )


if __name__ == "__main__":
    main()
