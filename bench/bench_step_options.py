"""What the training-step optimisations buy: the main job's policy with and without each one.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_step_options.py [--batch 16] [--repeats 30]

The policy is the main job's (`PLAYING_POLICY`: two frames, no token LayerNorm, dropout 0.1), one
step is forward, Eq. 6 loss, backward, gradient clipping at 10 (as lerobot-train does) and the
optimiser step, on preprocessed `(B, 2, 3, 252, 234)` inputs, at 2 threads. Variants:

- `before`: torch's default AdamW (on the CPU a loop of small ops per tensor);
- `fused AdamW (now)`: `--policy.optimizer_fused=true`, the default now;
- `fused AdamW + patch matmul (not kept)`: also the patch encoder's convolution computed as one
  matmul over its non-overlapping patches (tried and reverted: see docs/performance.md).

All variants start from the same weights and are timed round-robin, one step of each in turn, so
drifting load hits them alike; the table gives medians.

A second table times the Preprocessor on one training batch (`B x 2` frames of 210 x 160, one
thread, as lerobot-train runs it in its main process): Eq. 1 in the paper's order (subtract, resize,
normalise) against `dynamic_objects` (normalise at the source size, then resize), which the step uses now.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable

import numpy as np
import torch
import torch.nn.functional as F
from lerobot.configs import FeatureType, PolicyFeature
from torch import Tensor

from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy
from lerobot_swinplus.policy.patch_embedding import PatchEncoder
from lerobot_swinplus.policy.processor_swinplus import dynamic_objects, resize_bilinear

H, W = 252, 234
CONV_FORWARD = PatchEncoder.forward


def matmul_forward(self: PatchEncoder, x: Tensor) -> Tensor:
    """The patch encoder's convolution (kernel = stride) as one matmul over whole patches."""
    b, c, h, w = x.shape
    ph, pw = self.proj.kernel_size
    gh, gw = h // ph, w // pw
    x = x[..., : gh * ph, : gw * pw].reshape(b, c, gh, ph, gw, pw).permute(0, 2, 4, 1, 3, 5)
    return self.norm(F.linear(x.reshape(b, gh, gw, -1), self.proj.weight.flatten(1), self.proj.bias))


def main_job_policy(fused: bool) -> SwinPlusPolicy:
    cfg = SwinPlusConfig(
        device="cpu",
        action_names=["UP", "RIGHT", "LEFT", "DOWN"],
        input_features={"observation.image": PolicyFeature(FeatureType.VISUAL, (3, 210, 160))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (1,))},
        token_norm="none",
        n_obs_steps=2,
        dropout=0.1,
        optimizer_fused=fused,
    )
    torch.manual_seed(0)
    return SwinPlusPolicy(cfg).train()


def training_step(policy: SwinPlusPolicy, batch: dict[str, Tensor]) -> Callable[[], None]:
    """One training step of `policy` on `batch` as lerobot-train takes it: forward, Eq. 6 loss,
    backward, gradient clipping at the preset's norm and the preset's optimiser step."""
    preset = policy.config.get_optimizer_preset()
    opt = preset.build(policy.parameters())
    policy.train()

    def step() -> None:
        loss, _ = policy.forward(batch)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), preset.grad_clip_norm)
        opt.step()
        opt.zero_grad(set_to_none=True)

    return step


def make_step(fused: bool, matmul: bool, batch: dict[str, Tensor]) -> Callable[[], None]:
    run = training_step(main_job_policy(fused), batch)

    def step() -> None:
        PatchEncoder.forward = matmul_forward if matmul else CONV_FORWARD
        run()

    return step


def paper_order(frames: Tensor, background: Tensor, mean: Tensor, std: Tensor) -> Tensor:
    """The Preprocessor as it was: subtract, resize, normalise, each a pass of its own."""
    diff = resize_bilinear(frames - background, (H, W))
    return (diff - mean[:, None, None]) / std[:, None, None]


def time_preprocessor(n_frames: int, repeats: int) -> dict[str, float]:
    """Median ms of each Preprocessor path on `n_frames` frames, one thread, round-robin."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    frames, background = torch.rand(n_frames, 3, 210, 160), torch.rand(3, 210, 160)
    mean, std = torch.rand(3) - 0.5, torch.rand(3) + 0.1
    paths = {
        "subtract, resize, normalise (before)": lambda: paper_order(frames, background, mean, std),
        "dynamic_objects (now)": lambda: dynamic_objects(frames, background, mean, std, (H, W)),
    }
    times: dict[str, list[float]] = {name: [] for name in paths}
    for _ in range(repeats + 2):
        for name, path in paths.items():
            t = time.perf_counter()
            path()
            times[name].append(time.perf_counter() - t)
    torch.set_num_threads(threads)
    return {name: float(np.median(t[2:])) * 1e3 for name, t in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    torch.manual_seed(0)
    batch = {
        "observation.image": torch.randn(args.batch, 2, 3, H, W),
        "action": torch.randint(0, 4, (args.batch, 1)),
    }
    variants = {
        "before": make_step(False, False, batch),
        "fused AdamW (now)": make_step(True, False, batch),
        "fused AdamW + patch matmul (not kept)": make_step(True, True, batch),
    }
    for step in variants.values():
        step()
        step()
    times: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.repeats):
        for name, step in variants.items():
            t = time.perf_counter()
            step()
            times[name].append(time.perf_counter() - t)
    PatchEncoder.forward = CONV_FORWARD
    print(
        f"machine: {platform.machine()}, {torch.get_num_threads()} torch threads; torch {torch.__version__}"
    )
    print(f"main job policy, batch {args.batch}, {args.repeats} steps of each variant, round-robin\n")
    print("| variant | ms per step (median) | samples/s | vs before |")
    print("|---|---|---|---|")
    base = float(np.median(times["before"]))
    for name, t in times.items():
        ms = float(np.median(t))
        print(f"| {name} | {ms * 1e3:.1f} | {args.batch / ms:.1f} | {base / ms:.2f}x |")
    pre = time_preprocessor(2 * args.batch, args.repeats)
    print(f"\nPreprocessor, one training batch ({2 * args.batch} frames), 1 thread\n")
    print("| path | ms (median) | vs before |")
    print("|---|---|---|")
    before = pre["subtract, resize, normalise (before)"]
    for name, ms in pre.items():
        print(f"| {name} | {ms:.1f} | {before / ms:.2f}x |")


if __name__ == "__main__":
    main()
