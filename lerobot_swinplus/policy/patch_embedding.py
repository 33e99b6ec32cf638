"""The patch embeddings: an image `(B, C, H, W)`, or its frames unstacked (`Image`), -> a grid of tokens
`(B, H/ph, W/pw, D)`; and the per-token normalisation every stage of the image backbones shares.

- `PatchEncoder`: Swin+'s Patch Partitioner + convolution (kernel = stride = patch, Eq. 2).
- `LinearPatchEmbedding`: Swin's and ViT's flattened patches through one linear layer.

Both are linear in the image's channels, so at inference the queued frames go in unstacked, each
through its slice of the weight (`frame_sum`), instead of being copied into one stacked image first.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import torch.nn.functional as F
from torch import Tensor, nn

TOKEN_NORMS = ("layer", "none")


def token_norm(kind: str, dim: int) -> nn.Module:
    """The per-token normalisation: LayerNorm (Swin's and Table 3's) or none.

    After background removal most tokens hold (almost) nothing; LayerNorm rescales each token to unit
    variance, so an empty token speaks as loudly as the one holding the player. `none` keeps the
    magnitudes (see docs/quality.md for what that does to learning).
    """
    if kind not in TOKEN_NORMS:
        raise ValueError(f"`token_norm` must be one of {TOKEN_NORMS}, got {kind!r}")
    return nn.LayerNorm(dim) if kind == "layer" else nn.Identity()


Image = Tensor | tuple[Tensor, ...]
"""An image backbone's input: the image `(B, C, H, W)`, or its T frames `(B, C / T, H, W)` oldest first,
the image being their concatenation along the channels (`n_obs_steps` frames at inference)."""


def frame_sum(frames: tuple[Tensor, ...], weight: Tensor, bias: Tensor | None, apply: Callable) -> Tensor:
    """`apply(image, weight, bias)` of a map linear in the image's channels (weight dim 1), from its
    `frames` unstacked: each frame through its slice of `weight`, summed (equal within rounding)."""
    parts = weight.chunk(len(frames), dim=1)
    out = apply(frames[0], parts[0], bias)
    for frame, part in zip(frames[1:], parts[1:], strict=True):
        out = out + apply(frame, part, None)
    return out


class PatchEncoder(nn.Module):
    """Patch Partitioner + convolution (Eq. 2): `(B, C, H, W)` image (or its frames, `Image`) ->
    `(B, H/ph, W/pw, D)` tokens. For 30 games' two frames, stacking them and one convolution took 40 ms,
    a convolution per frame 14 ms (docs/performance.md).

    Beyond the paper, an optional nonlinear layer (`hidden` = 0: off, the paper's single linear map;
    see docs/quality.md): a patch convolution `hidden` wide followed by GELU and a 1x1 layer to `dim`.
    The first layer stays linear in the image's channels, so the frames still go in unstacked.
    """

    def __init__(
        self,
        in_channels: int,
        dim: int,
        patch: tuple[int, int],
        norm: str = "layer",
        hidden: int = 0,
    ):
        super().__init__()
        self.proj = nn.Conv2d(in_channels, hidden or dim, kernel_size=patch, stride=patch)
        self.out = nn.Conv2d(hidden, dim, 1) if hidden else None
        self.norm = token_norm(norm, dim)

    def forward(self, x: Image) -> Tensor:
        if isinstance(x, Tensor):
            y = self.proj(x)
        else:
            conv = partial(F.conv2d, stride=self.proj.stride, padding=self.proj.padding)
            y = frame_sum(x, self.proj.weight, self.proj.bias, conv)
        if self.out is not None:
            y = self.out(F.gelu(y))
        return self.norm(y.permute(0, 2, 3, 1))


class LinearPatchEmbedding(nn.Module):
    """Swin's linear embedding: flatten each patch's pixels and project them,
    `(B, C, H, W)` -> `(B, H/ph, W/pw, D)`. (The same function class as a conv with kernel = stride =
    patch; the paper contrasts the two, so the `swin` backbone keeps the linear form.)"""

    def __init__(self, in_channels: int, dim: int, patch: tuple[int, int], norm: str = "layer"):
        super().__init__()
        self.patch = patch
        self.proj = nn.Linear(in_channels * patch[0] * patch[1], dim)
        self.norm = token_norm(norm, dim)

    def patches(self, x: Tensor) -> Tensor:
        """`(B, C, H, W)` -> `(B, H/ph, W/pw, C * ph * pw)`, each patch's pixels channel-major."""
        b, c, h, w = x.shape
        ph, pw = self.patch
        # reshape, not view: the Preprocessor's output is channels-last in memory.
        x = x.reshape(b, c, h // ph, ph, w // pw, pw)
        return x.permute(0, 2, 4, 1, 3, 5).reshape(b, h // ph, w // pw, -1)

    def forward(self, x: Image) -> Tensor:
        if isinstance(x, Tensor):
            return self.norm(self.proj(self.patches(x)))

        def linear(frame: Tensor, weight: Tensor, bias: Tensor | None) -> Tensor:
            return F.linear(self.patches(frame), weight, bias)

        return self.norm(frame_sum(x, self.proj.weight, self.proj.bias, linear))
