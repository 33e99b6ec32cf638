"""`select_action` latency at batch 1, the way `lerobot-eval` calls it, for every backbone.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_inference.py [--calls 1000] [--threads 1 2]

One call = lerobot's `preprocess_observation` on the env's `{"pixels": (1, 210, 160, 3) uint8}`,
the policy preprocessor pipeline (rename, batch, device, normalise, swinplus Preprocessor:
background removal, resize to 252x234, normalisation), `select_action` under `inference_mode`, and
the postprocessor. p50 and p99 over `--calls` calls after 50 warm-up calls; backbones are
interleaved call by call so load drift hits them alike. The goal (issue 6): p50 <= 5 ms on the
2-core CPU.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from bench_train import policy as make_policy
from lerobot.envs.utils import preprocess_observation

from lerobot_swinplus import SwinPlusPolicy, make_swinplus_pre_post_processors

BACKBONES = ("swinplus", "swinplus+compile", "swin", "vit", "dt")


def parts(backbone: str):
    """The stages of one call, to time them apart: env obs -> tensors, preprocessor, policy, post.
    The policy reads the mean of its six heads; `+compile` adds `compile_inference` (compiled during
    the warm-up calls)."""
    name, *options = backbone.split("+")
    policy = make_policy(name).eval()
    policy.config.compile_inference = "compile" in options
    pre, post = synthetic_processors(policy)
    return preprocess_observation, pre, policy.select_action, post


def synthetic_processors(policy: SwinPlusPolicy):
    """`policy`'s pre- and postprocessor with a random background and identity normalisation (no
    dataset behind them), the policy reset for a new game."""
    pre, post = make_swinplus_pre_post_processors(policy.config)
    step = pre.steps[-1]
    step.background, step.mean, step.std = torch.rand(3, 210, 160), torch.zeros(3), torch.ones(3)
    policy.reset()
    return pre, post


def pipeline(backbone: str):
    to_tensors, pre, select, post = parts(backbone)

    def call(obs: dict[str, np.ndarray]) -> torch.Tensor:
        with torch.inference_mode():
            return post(select(pre(to_tensors(obs))))

    return call


def round_robin(
    calls: dict[str, Callable[[dict[str, np.ndarray]], Any]], frames: np.ndarray, n: int, warmup: int
) -> tuple[dict[str, list[float]], dict[str, Any]]:
    """Every call on the same frames, one call of each in turn, so load drift hits them alike: the
    seconds of each one's `n` calls after `warmup`, and each one's last output."""
    times: dict[str, list[float]] = {name: [] for name in calls}
    last: dict[str, Any] = {}
    for i in range(n + warmup):
        obs = {"pixels": frames[i % len(frames)]}
        for name, call in calls.items():
            t = time.perf_counter()
            last[name] = call(obs)
            if i >= warmup:
                times[name].append(time.perf_counter() - t)
    return times, last


def breakdown(backbone: str, frames: np.ndarray, calls: int) -> dict[str, float]:
    """Median ms of each stage over `calls` calls."""
    stages = parts(backbone)
    names = ("preprocess_observation", "policy preprocessor", "select_action", "postprocessor")
    times: dict[str, list[float]] = {n: [] for n in names}
    with torch.inference_mode():
        for i in range(calls + 20):
            x = {"pixels": frames[i % len(frames)]}
            for name, stage in zip(names, stages, strict=True):
                t = time.perf_counter()
                x = stage(x)
                if i >= 20:
                    times[name].append(time.perf_counter() - t)
    return {n: 1000 * float(np.median(t)) for n, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--calls", type=int, default=1000)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--backbones", nargs="+", default=list(BACKBONES))
    args = parser.parse_args()
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (64, 1, 210, 160, 3), dtype=np.uint8)
    calls = {b: pipeline(b) for b in args.backbones}
    print(f"machine: {platform.machine()}, torch {torch.__version__}\n")
    print("| backbone | threads | calls | p50 ms | p99 ms |")
    print("|---|---|---|---|---|")
    for threads in args.threads:
        torch.set_num_threads(threads)
        times, actions = round_robin(calls, frames, args.calls, warmup=50)
        assert all(action.shape == (1, 1) for action in actions.values())
        for b, ts in times.items():
            ms = np.asarray(ts) * 1000
            print(
                f"| {b} | {threads} | {len(ms)} | {np.percentile(ms, 50):.2f} | {np.percentile(ms, 99):.2f} |"
            )
    torch.set_num_threads(1)
    print("\nswinplus, 1 thread, median ms per stage:\n")
    print("| stage | ms |")
    print("|---|---|")
    for name, ms in breakdown("swinplus", frames, args.calls // 2).items():
        print(f"| {name} | {ms:.2f} |")


if __name__ == "__main__":
    main()
