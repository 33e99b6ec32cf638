"""What a smaller model input buys: the main job's training step at the input sizes and patches that
docs/quality.md measured as levers (rows 58-61b), and `select_action` at batch 1.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_input_size.py [--batch 16] [--repeats 12] [--calls 300]

The policy is the main job's (`recipes.SCALES["default"]`: two frames, no token LayerNorm, dropout
0.1, the hidden patch layer); only `input_size` and `patch_size` change, and with them the token grid
and the heads' width (each head reads its block's tokens flattened). One training step is forward,
Eq. 6 loss, backward, gradient clipping and the fused AdamW step on preprocessed `(B, 2, 3, H, W)`
inputs, at the process's threads. One inference call is the Preprocessor and `select_action` (eager,
the mean of the six heads) on a new `(1, 3, 210, 160)` screen. Variants run round-robin from the
same seed, so drifting load hits them alike; the tables give medians.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import time
from collections.abc import Callable

import numpy as np
import torch
from bench_inference import synthetic_processors
from bench_step_options import training_step
from bench_train import policy as make_policy

from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy
from lerobot_swinplus.jobs.recipes import SCALES

# name -> (input_size, patch_size); the first is Table 3's, which the main job uses.
VARIANTS: dict[str, tuple[tuple[int, int], tuple[int, int]]] = {
    "252x234, patch 18x13 (Table 3, the job's)": ((252, 234), (18, 13)),
    "210x160, patch 15x10": ((210, 160), (15, 10)),
    "210x160, patch 15x16": ((210, 160), (15, 16)),
    "126x117, patch 9x9": ((126, 117), (9, 9)),
}


def job_flags() -> dict[str, object]:
    """The default recipe's `--policy.FIELD=VALUE` flags as SwinPlusConfig keyword arguments, each
    value parsed to its field's type (that of the field's default)."""
    defaults = {f.name: f.default for f in dataclasses.fields(SwinPlusConfig)}
    flags: dict[str, object] = {}
    for arg in SCALES["default"].policy_args:
        name, value = arg.removeprefix("--policy.").split("=", 1)
        default = defaults[name]
        if isinstance(default, bool):
            flags[name] = value.lower() == "true"
        elif isinstance(default, int | float):
            flags[name] = type(default)(value)
        else:
            flags[name] = value
    return flags


def job_policy(size: tuple[int, int], patch: tuple[int, int]) -> SwinPlusPolicy:
    torch.manual_seed(0)
    return make_policy("swinplus", input_size=size, patch_size=patch, **job_flags())


def job_step(policy: SwinPlusPolicy, batch: int) -> Callable[[], None]:
    return training_step(
        policy,
        {
            "observation.image": torch.randn(batch, 2, 3, *policy.config.input_size),
            "action": torch.randint(0, 4, (batch, 1)),
        },
    )


def inference_call(policy: SwinPlusPolicy) -> Callable[[], None]:
    policy.eval()
    pre, _ = synthetic_processors(policy)
    # A new screen each call: `select_action` skips the forward of a game whose input did not change.
    screens = torch.rand(8, 1, 3, 210, 160)
    calls = iter(range(10**9))

    def call() -> None:
        with torch.inference_mode():
            policy.select_action(pre({"observation.image": screens[next(calls) % len(screens)]}))

    return call


def round_robin(calls: dict[str, Callable[[], None]], n: int, warmup: int) -> dict[str, float]:
    """Median seconds of each call over `n` rounds after `warmup`, one call of each in turn."""
    for _ in range(warmup):
        for call in calls.values():
            call()
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(n):
        for name, call in calls.items():
            t = time.perf_counter()
            call()
            times[name].append(time.perf_counter() - t)
    return {name: float(np.median(t)) for name, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=12, help="training steps of each variant")
    parser.add_argument("--calls", type=int, default=300, help="select_action calls of each variant")
    args = parser.parse_args()
    policies = {name: job_policy(*shape) for name, shape in VARIANTS.items()}
    step_s = round_robin({n: job_step(p, args.batch) for n, p in policies.items()}, args.repeats, 2)
    call_s = round_robin({n: inference_call(p) for n, p in policies.items()}, args.calls, 20)
    print(
        f"machine: {platform.machine()}, {torch.get_num_threads()} torch threads; torch {torch.__version__}"
    )
    print(f"main job policy, training batch {args.batch}: {args.repeats} steps of each variant, round-robin;")
    print(f"select_action at batch 1: {args.calls} calls of each, round-robin\n")
    print(
        "| input, patch | tokens (stage 1) | parameters | training step | samples/s | vs the job's | "
        "select_action p50 |"
    )
    print("|---|---|---|---|---|---|---|")
    base = next(iter(step_s.values()))
    for name, policy in policies.items():
        (h, w), (ph, pw) = VARIANTS[name]
        params = sum(p.numel() for p in policy.parameters())
        s = step_s[name]
        print(
            f"| {name} | {h // ph} x {w // pw} = {(h // ph) * (w // pw)} | {params / 1e6:.2f} M | "
            f"{s * 1e3:.1f} ms | {args.batch / s:.1f} | {base / s:.2f}x | {call_s[name] * 1e3:.2f} ms |"
        )


if __name__ == "__main__":
    main()
