"""Window bookkeeping for Swin-style attention: partition, reverse, padding and the masks.

Conventions: token grids are channels-last `(B, H, W, C)`; a window holds `N = w * w` tokens in
row-major order; windows are numbered row-major over the padded grid.

The padding handler follows the paper (Eq. 3-5): pad the grid up to a multiple of the window
*first*, then cyclically shift, so the padding indicator moves with the tokens and the shift mask
is computed on the padded grid. timm rolls first and pads second, which labels the shift regions
wrongly when the grid does not divide by the window (see docs/architecture.md).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor


def padded_size(n: int, window: int) -> int:
    """Eq. 3 with the paper's intent: add `W - n % W` tokens only when `n % W != 0`."""
    return n + (-n) % window


def pad_grid(x: Tensor, window: int) -> Tensor:
    """Zero-pad `(B, H, W, C)` at the bottom and right to multiples of `window`."""
    _, h, w, _ = x.shape
    pad_h, pad_w = padded_size(h, window) - h, padded_size(w, window) - w
    if pad_h == 0 and pad_w == 0:
        return x
    # F.pad pads the last dims first: (C_left, C_right, W_left, W_right, H_top, H_bottom).
    return F.pad(x, (0, 0, 0, pad_w, 0, pad_h))


def window_partition(x: Tensor, window: int) -> Tensor:
    """`(B, H, W, C)` with H, W multiples of `window` -> `(B, nW, N, C)`, N = window**2."""
    b, h, w, c = x.shape
    # (B, H/w, w, W/w, w, C) -> (B, H/w, W/w, w, w, C)
    x = x.view(b, h // window, window, w // window, window, c).permute(0, 1, 3, 2, 4, 5)
    return x.reshape(b, (h // window) * (w // window), window * window, c)


def window_reverse(windows: Tensor, window: int, h: int, w: int) -> Tensor:
    """Inverse of `window_partition`: `(B, nW, N, C)` -> `(B, H, W, C)`."""
    b, _, _, c = windows.shape
    x = windows.view(b, h // window, w // window, window, window, c).permute(0, 1, 3, 2, 4, 5)
    return x.reshape(b, h, w, c)


def shift_region_labels(hp: int, wp: int, window: int, shift: int) -> Tensor:
    """`(Hp, Wp)` int labels of the regions that a cyclic shift by `shift` glues together.

    After `roll(-shift)` the last `shift` rows/columns come from the opposite border; tokens of
    different regions that land in one window must not attend to each other (Swin's shift mask).
    """
    labels = torch.zeros(hp, wp, dtype=torch.long)
    if shift == 0:
        return labels
    bounds_h = ((0, hp - window), (hp - window, hp - shift), (hp - shift, hp))
    bounds_w = ((0, wp - window), (wp - window, wp - shift), (wp - shift, wp))
    region = 0
    for h0, h1 in bounds_h:
        for w0, w1 in bounds_w:
            labels[max(h0, 0) : h1, max(w0, 0) : w1] = region
            region += 1
    return labels


def padding_indicator(h: int, w: int, window: int, shift: int) -> Tensor:
    """`(Hp, Wp)` bool, True at padded positions, rolled with the tokens when `shift > 0`."""
    hp, wp = padded_size(h, window), padded_size(w, window)
    pad = torch.ones(hp, wp, dtype=torch.bool)
    pad[:h, :w] = False
    if shift:
        pad = torch.roll(pad, shifts=(-shift, -shift), dims=(0, 1))
    return pad


def build_attention_mask(h: int, w: int, window: int, shift: int, mask_value: float = -100.0) -> Tensor:
    """Additive attention mask `(nW, N, N)` for a real grid of `h x w` tokens (Eq. 4-5).

    Entry `[n, i, j]` is added to the score of query i on key j in window n:
    `mask_value` where key j is padding (the padding mask d), else `mask_value` where i and j come
    from different shift regions (the cyclic shift mask c), else 0. The shift mask is 0 at padded
    keys, as the paper says, so a padded key gets exactly `mask_value`, not twice it. A finite
    value (not -inf) keeps every query's softmax finite.
    """
    hp, wp = padded_size(h, window), padded_size(w, window)
    labels = window_partition(shift_region_labels(hp, wp, window, shift)[None, :, :, None], window)[
        0, :, :, 0
    ]
    pad = window_partition(padding_indicator(h, w, window, shift)[None, :, :, None], window)[0, :, :, 0]
    shift_mask = (labels[:, :, None] != labels[:, None, :]).float() * mask_value  # (nW, N, N)
    pad_keys = pad[:, None, :].expand_as(shift_mask)
    return torch.where(pad_keys, torch.full_like(shift_mask, mask_value), shift_mask)


def relative_position_index(window: int) -> Tensor:
    """`(N, N)` index into a `((2w-1)**2, heads)` relative position bias table (as in Swin)."""
    coords = torch.stack(torch.meshgrid(torch.arange(window), torch.arange(window), indexing="ij"))
    coords = coords.flatten(1)  # (2, N)
    rel = coords[:, :, None] - coords[:, None, :] + (window - 1)  # (2, N, N), shifted to >= 0
    return rel[0] * (2 * window - 1) + rel[1]


def cpu_inference(x: Tensor) -> bool:
    """Whether `x` is computed on the CPU without autograd: where the window attention's explicit path
    and `window_softmax` beat the fused kernels (`bench/probe_attention.py`)."""
    return not torch.is_grad_enabled() and x.device.type == "cpu"


def window_softmax(scores: Tensor) -> Tensor:
    """Softmax over the last dim of attention scores `(..., N, N)`.

    In `cpu_inference` it is decomposed (subtract the row max, exp, divide by the sum, in place):
    aten's softmax kernel vectorises along the row, and the rows of a 3 x 3 window are 9 wide, so the
    passes over whole tensors were 2.3-2.6x faster at 30 games (`bench/probe_attention.py`). Equal to
    `softmax` within float rounding (`tests/test_fast_paths.py` holds them within 1e-6).
    """
    if not cpu_inference(scores):
        return scores.softmax(dim=-1)
    weights = (scores - scores.amax(dim=-1, keepdim=True)).exp_()
    return weights.div_(weights.sum(dim=-1, keepdim=True))
