"""The swinplus optimiser and schedule presets (`SwinPlusConfig.get_optimizer_preset` / `..._scheduler_preset`)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.optim import AdamWConfig, OptimizerConfig
from lerobot.optim.schedulers import CosineDecayWithWarmupSchedulerConfig

# lerobot's cosine schedule shrinks warm-up and decay together when a run is shorter than its decay
# steps: a decay far longer than any run makes both proportional to the run.
_COSINE_DECAY_STEPS = 1_000_000


@OptimizerConfig.register_subclass("swinplus_adamw")
@dataclass
class FusedAdamWConfig(AdamWConfig):
    """lerobot's AdamW config with torch's `fused` switch (passed through by `AdamWConfig.build`).

    The fused kernel makes the same update in one pass over all parameters; without it, torch's CPU
    default is a Python loop of small ops per tensor. The main job's training step is 1.13x faster
    with it (docs/performance.md).
    """

    fused: bool = True


def cosine_schedule(lr: float, warmup: float = 0.02) -> CosineDecayWithWarmupSchedulerConfig:
    """A linear warm-up over the first `warmup` share of the run's steps, then cosine decay to
    `lr / 100` at the run's last step."""
    return CosineDecayWithWarmupSchedulerConfig(
        num_warmup_steps=round(warmup * _COSINE_DECAY_STEPS),
        num_decay_steps=_COSINE_DECAY_STEPS,
        peak_lr=lr,
        decay_lr=lr / 100,
    )
