"""Additions to behaviour cloning that the paper does not have, each off by default:

* `random_shift`: image augmentation in training (`--policy.augment_shift=K`). Every sample is
  translated by its own integer offset in [-K, K] on both axes, the image's edge replicated, as DrQ
  and RAD shift Atari frames. The stacked frames of one sample move together, so the motion between
  them is kept. Swin+'s cyclic shifts rearrange tokens inside the network; this moves the input.
* `drop_history`: history dropout in training (`--policy.history_dropout=P`). A share P of the
  samples sees its earlier frames replaced by the current one, a still board as at an episode's start,
  so the press must be read off the current frame's positions and not off the motion between frames
  alone (ChauffeurNet's past-motion dropout, Bansal et al. 2018, against the copycat problem below).
* `WeightAverage`: an exponential moving average of the weights (`--policy.ema_decay=D`), updated after
  every optimiser step through lerobot-train's `policy.update()` hook, bias-corrected like Adam's
  moments, and saved beside the weights as `ema.safetensors`; `--policy.play_ema=true` plays it.
* `travel_weights`: per-sample loss weights (`--policy.travel_weight=W`) that weigh the frames where
  the expert travels, scoring nothing in the next `travel_horizon` decisions, W times the others;
  aimed at the stalled lives (`game/life_ends.py`), where the player walks emptied corridors.
* `keyframe_weights`: the same for the frames where the expert changes its press
  (`--policy.keyframe_weight=W`), against copying the press before, which the motion between the
  stacked frames shows (the copycat problem of Wen et al. 2020; a plain form of their 2021 keyframe
  weighting). `loss_weights` combines the two as the config asks.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from lerobot.utils.constants import ACTION, REWARD
from safetensors.torch import load_file, save_file
from torch import Tensor, nn

EMA_FILE = "ema.safetensors"


def random_shift(x: Tensor, pad: int, generator: torch.Generator | None = None) -> Tensor:
    """`(B, C, H, W)` -> `(B, C, H, W)`: sample `b` is `x[b]` moved by `(dy, dx)` in `[-pad, pad]^2`.

    The pixels moved in from outside repeat the nearest edge pixel (`replicate` padding): after the
    Preprocessor's background removal an edge is empty board, so nothing new appears.
    """
    if pad == 0:
        return x
    b, _, h, w = x.shape
    padded = F.pad(x, (pad, pad, pad, pad), mode="replicate")
    offsets = torch.randint(0, 2 * pad + 1, (b, 2), generator=generator).tolist()
    return torch.stack([padded[i, :, oy : oy + h, ox : ox + w] for i, (oy, ox) in enumerate(offsets)])


def drop_history(x: Tensor, frames: int, p: float, generator: torch.Generator | None = None) -> Tensor:
    """`(B, T * C, H, W)` (T = `frames` stacked oldest first) -> the same, where each sample with
    probability `p` has its `T - 1` earlier frames replaced by copies of its last one."""
    if p == 0.0 or frames == 1:
        return x
    drop = torch.rand(x.shape[0], generator=generator) < p
    current = x[:, -(x.shape[1] // frames) :]
    return torch.where(drop.to(x.device)[:, None, None, None], current.repeat(1, frames, 1, 1), x)


def travelling(reward: Tensor, pad: Tensor | None) -> Tensor:
    """`(B,)` bool: `reward` `(B, H)` (a decision's reward and the next `H - 1`; `pad` `(B, H)` marks
    those past the episode's end, which do not count) holds no points."""
    if pad is not None:
        reward = reward.masked_fill(pad.reshape(reward.shape).bool(), 0.0)
    return ~(reward > 0).any(1)


def travel_weights(reward: Tensor, pad: Tensor | None, weight: float) -> Tensor:
    """`(B,)` loss weights, mean 1: `weight` on the `travelling` samples of `reward` `(B, H)`, 1
    elsewhere. The rescaling to mean 1 keeps the loss's scale, so only the mix of frames changes."""
    w = torch.where(travelling(reward, pad), weight, 1.0)
    return w / w.mean()


def keyframes(action: Tensor, pad: Tensor | None) -> Tensor:
    """`(B,)` bool: the labelled press `action[:, 1]` differs from the one before it, `action[:, 0]`
    (`(B, 2)`); where that one is before the episode's start (`pad[:, 0]`) nothing changed."""
    changed = action[:, 0] != action[:, 1]
    return changed if pad is None else changed & ~pad.reshape(action.shape).bool()[:, 0]


def keyframe_weights(action: Tensor, pad: Tensor | None, weight: float) -> Tensor:
    """`(B,)` loss weights, mean 1: `weight` on the `keyframes` of `action` `(B, 2)`, 1 elsewhere."""
    w = torch.where(keyframes(action, pad), weight, 1.0)
    return w / w.mean()


def loss_weights(config: Any, batch: dict[str, Tensor], n: int) -> Tensor | None:
    """`(n,)` per-sample loss weights of a training batch, mean 1, or None where both weights are 1:
    the product of `travel_weights` and `keyframe_weights` as `config` asks, rescaled."""
    w = None
    if config.travel_weight != 1.0:
        if REWARD not in batch:
            raise ValueError(
                f"`travel_weight`={config.travel_weight} needs the dataset's `{REWARD}` feature, which "
                f"the batch lacks (it has {sorted(batch)})"
            )
        reward = batch[REWARD].reshape(n, -1).float()
        w = travel_weights(reward, batch.get(f"{REWARD}_is_pad"), config.travel_weight)
    if config.keyframe_weight != 1.0:
        presses = keyframe_weights(
            batch[ACTION].reshape(n, -1), batch.get(f"{ACTION}_is_pad"), config.keyframe_weight
        )
        w = presses if w is None else w * presses / (w * presses).mean()
    return w


class WeightAverage:
    """Exponential moving average of a module's parameters, `decay` per update.

    The average starts at zero and is divided by `1 - decay ** updates` when read (Adam's bias
    correction), so the initial weights do not linger in it however short the run.
    """

    def __init__(self, module: nn.Module, decay: float) -> None:
        self.decay = decay
        self.updates = 0
        self.names = [n for n, _ in module.named_parameters()]
        self.sums = [torch.zeros_like(p, dtype=torch.float32) for _, p in module.named_parameters()]

    @torch.no_grad()
    def update(self, module: nn.Module) -> None:
        params = [p.detach().float() for _, p in module.named_parameters()]
        torch._foreach_lerp_(self.sums, params, 1.0 - self.decay)
        self.updates += 1

    def state_dict(self) -> dict[str, Tensor]:
        """The averaged parameters by name (bias-corrected), for `module.load_state_dict(strict=False)`."""
        scale = 1.0 / (1.0 - self.decay**self.updates) if self.updates else 0.0
        return {n: (s * scale).contiguous() for n, s in zip(self.names, self.sums, strict=True)}

    def save(self, directory: Path, prefix: str = "") -> None:
        """`directory/ema.safetensors`: the averaged parameters, names prefixed as in the owner's state dict."""
        if self.updates:
            save_file({prefix + n: t for n, t in self.state_dict().items()}, str(directory / EMA_FILE))


def load_average(module: nn.Module, directory: Path) -> None:
    """Load `directory/ema.safetensors` into `module` in place of its trained parameters."""
    path = directory / EMA_FILE
    if not path.is_file():
        raise FileNotFoundError(
            f"--policy.play_ema=true but {path} does not exist: train with --policy.ema_decay"
        )
    result = module.load_state_dict(load_file(str(path)), strict=False)
    if result.unexpected_keys:
        raise ValueError(f"{path} holds names the model does not have: {result.unexpected_keys[:3]}")
