"""The swinplus optimiser and schedule presets (`SwinPlusConfig.get_optimizer_preset` / `..._scheduler_preset`)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.optim import AdamWConfig, OptimizerConfig
from lerobot.optim.schedulers import CosineDecayWithWarmupSchedulerConfig

# lerobot's cosine schedule shrinks warm-up and decay together when a run is shorter than its decay
# steps: a decay far longer than any run makes both proportional to the run (2 % warm-up).
_COSINE_DECAY_STEPS = 1_000_000
_COSINE_WARMUP_STEPS = 20_000


@OptimizerConfig.register_subclass("swinplus_adamw")
@dataclass
class FusedAdamWConfig(AdamWConfig):
    """lerobot's AdamW config with torch's `fused` switch (passed through by `AdamWConfig.build`).

    The fused kernel makes the same update in one pass over all parameters; without it, torch's CPU
    default is a Python loop of small ops per tensor. The main job's training step is 1.13x faster
    with it (docs/performance.md).
    """

    fused: bool = True


def cosine_schedule(lr: float) -> CosineDecayWithWarmupSchedulerConfig:
    """A linear warm-up over the first 2 % of the run's steps, then cosine decay to `lr / 100`."""
    return CosineDecayWithWarmupSchedulerConfig(
        num_warmup_steps=_COSINE_WARMUP_STEPS,
        num_decay_steps=_COSINE_DECAY_STEPS,
        peak_lr=lr,
        decay_lr=lr / 100,
    )
