"""Ordinary training options that the paper does not have, each off by default:

* `random_shift`: image augmentation in training (`--policy.augment_shift=K`). Every sample is
  translated by its own integer offset in [-K, K] on both axes, the image's edge replicated, as DrQ
  and RAD shift Atari frames. The stacked frames of one sample move together, so the motion between
  them is kept. Swin+'s cyclic shifts rearrange tokens inside the network; this moves the input.
* `WeightAverage`: an exponential moving average of the weights (`--policy.ema_decay=D`), updated after
  every optimiser step through lerobot-train's `policy.update()` hook, bias-corrected like Adam's
  moments, and saved beside the weights as `ema.safetensors`; `--policy.play_ema=true` plays it.
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F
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
