"""Training-step throughput of every backbone against timm's Swin, with FLOPs against the matmul peak.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_train.py [--batch-sizes 16 64] [--repeats 7]

One step = forward, loss, backward and AdamW step on preprocessed `(B, 3, 252, 234)` inputs
(`dt`: a context of 4 such frames per sample). All models are timed round-robin in the same run
(one step of each in turn, `--repeats` rounds), so drifting machine load hits all of them alike;
the table reports medians and ratios.

Rows:
- `swinplus`, `swin`, `vit`, `dt`: the policy as `lerobot-train` trains it (six heads, Eq. 6 loss).
- `timm Swin`: `timm.models.swin_transformer.SwinTransformer` at the closest equivalent of Table 3
  (same 18x13 patches and 14x18 token grid, depths (3, 3), heads (4, 4), window 3, embed 32,
  drop-path 0). timm's patch merging halves 4C to 2C, so its stage 2 has 64 channels, not 128,
  and it has one mean-pooled linear head instead of six flattening heads.
- `swinplus backbone @ timm dims` vs `timm Swin`: our backbone built with timm's dims (32, 64)
  and timm's head (LayerNorm, mean pool, linear): the same network size, so the ratio measures
  the implementation (padding masks, shift handling, attention kernel), not the design.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from lerobot.configs import FeatureType, PolicyFeature
from torch import Tensor, nn
from torch.utils.flop_counter import FlopCounterMode

from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy
from lerobot_swinplus.policy.backbone_swinplus import SwinPlusBackbone

ACTIONS = ["UP", "RIGHT", "LEFT", "DOWN"]
H, W = 252, 234


def policy(backbone: str, **config: Any) -> SwinPlusPolicy:
    """A fresh policy of `backbone` for the Ms. Pac-Man features; `config`: more SwinPlusConfig fields."""
    cfg = SwinPlusConfig(
        device="cpu",
        backbone=backbone,
        action_names=ACTIONS,
        input_features={"observation.image": PolicyFeature(FeatureType.VISUAL, (3, 210, 160))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (1,))},
        **config,
    )
    return SwinPlusPolicy(cfg)


def policy_batch(p: SwinPlusPolicy, b: int) -> dict[str, Tensor]:
    cfg = p.config
    if cfg.backbone != "dt":
        return {"observation.image": torch.randn(b, 3, H, W), "action": torch.randint(0, 4, (b, 1))}
    k, n_r = cfg.dt_context, len(cfg.reward_delta_indices)
    return {
        "observation.image": torch.randn(b, k, 3, H, W),
        "observation.image_is_pad": torch.zeros(b, k, dtype=torch.bool),
        "action": torch.randint(0, 4, (b, k, 1)),
        "next.reward": torch.rand(b, n_r, 1),
        "next.reward_is_pad": torch.zeros(b, n_r, dtype=torch.bool),
    }


def timm_swin() -> nn.Module:
    from timm.models.swin_transformer import SwinTransformer

    return SwinTransformer(
        img_size=(H, W),
        patch_size=(18, 13),
        num_classes=len(ACTIONS),
        embed_dim=32,
        depths=(3, 3),
        num_heads=(4, 4),
        window_size=3,
        drop_path_rate=0.0,
    )


class OursAtTimmDims(nn.Module):
    """Our Swin+ backbone with timm's stage dims (32, 64) and timm's classifier head."""

    def __init__(self) -> None:
        super().__init__()
        self.backbone = SwinPlusBackbone(
            3, (H, W), (18, 13), embed_dims=(32, 64), depths=(3, 3), num_heads=(4, 4), window=3, shift=2
        )
        self.norm = nn.LayerNorm(64)
        self.head = nn.Linear(64, len(ACTIONS))

    def forward(self, x: Tensor) -> Tensor:
        return self.head(self.norm(self.backbone(x)[-1]).mean(dim=(1, 2)))


def make_step(model: nn.Module, loss_fn: Callable[[], Tensor]) -> Callable[[], None]:
    opt = torch.optim.AdamW(model.parameters(), lr=3e-4)
    model.train()

    def step() -> None:
        loss = loss_fn()
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)

    return step


def candidates(b: int) -> dict[str, tuple[nn.Module, Callable[[], None]]]:
    out = {}
    for name in ("swinplus", "swin", "vit", "dt"):
        p = policy(name)
        batch = policy_batch(p, b)
        out[name] = (p, make_step(p, lambda p=p, batch=batch: p.forward(batch)[0]))
    x, y = torch.randn(b, 3, H, W), torch.randint(0, 4, (b,))
    for name, model in (("timm Swin", timm_swin()), ("swinplus backbone @ timm dims", OursAtTimmDims())):
        out[name] = (model, make_step(model, lambda m=model: F.cross_entropy(m(x), y)))
    return out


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
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    torch.manual_seed(0)
    import timm

    print(
        f"machine: {platform.machine()}, {torch.get_num_threads()} torch threads; torch {torch.__version__}, "
        f"timm {timm.__version__}"
    )
    peak = matmul_peak()
    print(f"matmul peak (2048^3 float32 torch.mm): {peak / 1e9:.1f} GFLOP/s\n")
    print("| model | batch | params | samples/s (median) | vs timm Swin | GFLOP/sample | GFLOP/s | of peak |")
    print("|---|---|---|---|---|---|---|---|")
    for b in args.batch_sizes:
        models = candidates(b)
        flops = {}
        for name, (_, step) in models.items():
            with FlopCounterMode(display=False) as counter:
                step()
            flops[name] = counter.get_total_flops() / b
            step()  # warm-up
        times: dict[str, list[float]] = {name: [] for name in models}
        for _ in range(args.repeats):
            for name, (_, step) in models.items():
                t = time.perf_counter()
                step()
                times[name].append(time.perf_counter() - t)
        sps = {name: b / float(np.median(t)) for name, t in times.items()}
        for name, (model, _) in models.items():
            n_params = sum(p.numel() for p in model.parameters()) / 1e6
            achieved = sps[name] * flops[name]
            print(
                f"| {name} | {b} | {n_params:.2f} M | {sps[name]:.1f} | {sps[name] / sps['timm Swin']:.2f}x | "
                f"{flops[name] / 1e9:.3f} | {achieved / 1e9:.1f} | {achieved / peak:.0%} |"
            )


if __name__ == "__main__":
    main()
