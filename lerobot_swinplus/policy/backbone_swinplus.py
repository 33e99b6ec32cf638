"""The Swin Transformer+ backbone (Park & Sung 2023, section 3.3).

Patch Encoder (a conv with kernel = stride = patch) -> stage 1 -> patch merging -> stage 2.
Each stage has three Swin+ blocks, and every block's output is returned (for the Action model):

    (a) plain     pad -> window attention (padding mask) -> crop
    (b) shift     pad -> roll(-s) -> window attention (shift + padding mask) -> roll back -> crop,
                  then the block's output keeps the shifted arrangement: roll(-s) on the real grid.
                  This rearrangement of object tokens is the paper's augmentation.
    (c) reverse   the same shifted attention on (b)'s arrangement, then roll(+s) on the real grid,
                  restoring the stage's original token order.

The same class builds the standard Swin Transformer used as a Table 4 comparison
(`block_order="swin"`, `patch_embedding="linear"`, `use_padding_mask=False`): blocks alternate
W-MSA and SW-MSA, and the shifted one rolls back right after attention (our `reverse` mode with
no preceding shift), so every block's output is in the original token order.

Removing the padded rows/columns from a padded grid rolled by -s leaves exactly the real grid
rolled by -s, so "(b) keeps the shifted order and crops" equals "roll the real grid by -s"; that
is how block (b)'s output order is defined and tested.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .patch_embedding import Image, LinearPatchEmbedding, PatchEncoder, token_norm
from .swin_ops import (
    build_attention_mask,
    cpu_inference,
    pad_grid,
    padded_size,
    relative_position_index,
    window_partition,
    window_reverse,
    window_softmax,
)

BLOCK_MODES = ("plain", "shift", "reverse")


def block_modes(depth: int) -> tuple[str, ...]:
    """Block order of a stage: plain, then shifts without reverse, the last one reverses.

    depth 3 -> (plain, shift, reverse); depth 1 -> (plain,); depth 2 -> (plain, reverse).
    """
    if depth == 1:
        return ("plain",)
    return ("plain",) + ("shift",) * (depth - 2) + ("reverse",)


def swin_block_modes(depth: int) -> tuple[str, ...]:
    """Standard Swin order: W-MSA, SW-MSA (rolled back after attention), W-MSA, ..."""
    return tuple("plain" if k % 2 == 0 else "reverse" for k in range(depth))


def sdpa_pays(x: Tensor) -> bool:
    """Whether to take fused SDPA for `x`: with autograd, or off the CPU. On the CPU without autograd the
    explicit matmuls with `window_softmax` are 8-20 % faster on 3 x 3 windows (4.0 against 4.3 ms a
    stage-1 call at 30 games, 0.43 against 0.53 at one); with autograd the two are within 5 %, and
    SDPA keeps no score tensor for the backward (`bench/probe_attention.py`, docs/performance.md)."""
    return not cpu_inference(x)


class WindowAttention(nn.Module):
    """Multi-head self-attention inside windows with a relative position bias.

    `forward` takes `(B, nW, N, C)` windows and an additive mask `(nW, N, N)` or None.
    `fused=True` goes through `F.scaled_dot_product_attention` where autograd is on or off the CPU;
    the explicit path computes the same thing (CPU inference, `fused=False`) and can keep the
    attention weights (`keep_weights`) for inspection.
    """

    def __init__(
        self, dim: int, num_heads: int, window: int, attn_dropout: float = 0.0, proj_dropout: float = 0.0
    ):
        super().__init__()
        self.num_heads = num_heads
        self.head_dim = dim // num_heads
        self.window = window
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)
        self.attn_dropout = attn_dropout
        self.proj_drop = nn.Dropout(proj_dropout)
        self.relative_position_bias_table = nn.Parameter(torch.zeros((2 * window - 1) ** 2, num_heads))
        nn.init.trunc_normal_(self.relative_position_bias_table, std=0.02)
        self.register_buffer("relative_position_index", relative_position_index(window), persistent=False)
        self._bias_cache: tuple[tuple, Tensor] | None = None
        self.fused = True
        self.keep_weights = False
        self.last_weights: Tensor | None = None

    def relative_position_bias(self) -> Tensor:
        """`(heads, N, N)` bias looked up from the table."""
        n = self.window * self.window
        bias = self.relative_position_bias_table[self.relative_position_index.view(-1)]
        return bias.view(n, n, self.num_heads).permute(2, 0, 1)

    def bias_and_mask(self, mask: Tensor | None, nw: int) -> Tensor:
        """`(nW, heads, N, N)`: relative position bias plus the block's mask.

        Without autograd (evaluation) the sum is cached: it depends only on the bias table and the
        fixed mask. The key holds the table's storage and version counter (bumped by
        `load_state_dict` and optimiser steps, a new storage after `.to(device)`), so a changed
        table is never served stale.
        """
        if torch.compiler.is_compiling():
            # A compiled graph fuses the lookup into its kernels; it cannot key a cache on storage.
            return self._biased_mask(mask, nw)
        if torch.is_grad_enabled():
            self._bias_cache = None  # training moves the table every step
            return self._biased_mask(mask, nw)
        table = self.relative_position_bias_table
        key = (table.data_ptr(), table._version, None if mask is None else mask.data_ptr(), nw)
        if self._bias_cache is None or self._bias_cache[0] != key:
            self._bias_cache = (key, self._biased_mask(mask, nw))
        return self._bias_cache[1]

    def _biased_mask(self, mask: Tensor | None, nw: int) -> Tensor:
        bias = self.relative_position_bias()[None]  # (1, heads, N, N)
        return bias + mask[:, None] if mask is not None else bias.expand(nw, -1, -1, -1)

    def forward(self, x: Tensor, mask: Tensor | None) -> Tensor:
        b, nw, n, c = x.shape
        # (B, nW, N, 3C) -> (3, B, nW, heads, N, head_dim)
        qkv = self.qkv(x).view(b, nw, n, 3, self.num_heads, self.head_dim).permute(3, 0, 1, 4, 2, 5)
        q, k, v = qkv.unbind(0)
        bias = self.bias_and_mask(mask, nw)  # (nW, heads, N, N)
        dropout = self.attn_dropout if self.training else 0.0
        if self.fused and sdpa_pays(x) and not self.keep_weights:
            # 4-D (B, nW*heads, N, d) with a mask broadcast over B: the layout SDPA's fused CPU
            # kernels take (5-D inputs fall back to the math path).
            q, k, v = (t.reshape(b, nw * self.num_heads, n, self.head_dim) for t in (q, k, v))
            out = F.scaled_dot_product_attention(
                q, k, v, attn_mask=bias.reshape(1, nw * self.num_heads, n, n), dropout_p=dropout
            )
            out = out.view(b, nw, self.num_heads, n, self.head_dim)
        else:
            scores = (q * self.head_dim**-0.5) @ k.transpose(-2, -1) + bias
            weights = window_softmax(scores)
            if self.keep_weights:
                self.last_weights = weights.detach()
            out = F.dropout(weights, dropout, self.training) @ v
        # (B, nW, heads, N, head_dim) -> (B, nW, N, C)
        out = out.transpose(2, 3).reshape(b, nw, n, c)
        return self.proj_drop(self.proj(out))


class SwinPlusBlock(nn.Module):
    """One Swin+ block on a fixed `grid = (H, W)` of tokens: `(B, H, W, C)` -> `(B, H, W, C)`.

    `mode` is one of `plain`, `shift`, `reverse` (see the module docstring). The attention mask
    depends only on the grid, window and shift, so it is built once here and cached as a
    non-persistent buffer (it moves with `.to(device)` and is not saved in checkpoints).
    `use_padding_mask=False` drops the padding mask (the standard Swin behaviour, for comparison).
    """

    def __init__(
        self,
        dim: int,
        num_heads: int,
        grid: tuple[int, int],
        window: int,
        shift: int,
        mode: str,
        mlp_ratio: float = 4.0,
        attn_dropout: float = 0.0,
        proj_dropout: float = 0.0,
        mask_value: float = -100.0,
        use_padding_mask: bool = True,
        preceding_shifts: int = 0,
        norm: str = "layer",
    ):
        super().__init__()
        if mode not in BLOCK_MODES:
            raise ValueError(f"`mode` must be one of {BLOCK_MODES}, got {mode!r}")
        self.grid = grid
        self.window = window
        self.mode = mode
        self.shift = 0 if mode == "plain" else shift
        # A `reverse` block undoes the arrangement left by the `shift` blocks before it.
        self.preceding_shifts = preceding_shifts if mode == "reverse" else 0
        self.norm1 = token_norm(norm, dim)
        self.attn = WindowAttention(dim, num_heads, window, attn_dropout, proj_dropout)
        self.norm2 = token_norm(norm, dim)
        hidden = int(dim * mlp_ratio)
        self.mlp = nn.Sequential(
            nn.Linear(dim, hidden),
            nn.GELU(),
            nn.Dropout(proj_dropout),
            nn.Linear(hidden, dim),
            nn.Dropout(proj_dropout),
        )
        h, w = grid
        if not use_padding_mask:
            # Treat the padded grid as real: only the shift mask remains.
            h, w = padded_size(h, window), padded_size(w, window)
        mask = build_attention_mask(h, w, window, self.shift, mask_value)
        # A mask of all zeros (no padding, no shift) is skipped in forward.
        self.register_buffer("attn_mask", mask if bool(mask.any()) else None, persistent=False)

    def attention(self, x: Tensor) -> Tensor:
        """Padding handler + (shifted) window attention + padding handler: `(B, H, W, C)` in/out."""
        h, w = self.grid
        x = pad_grid(x, self.window)
        hp, wp = x.shape[1], x.shape[2]
        if self.shift:
            x = torch.roll(x, shifts=(-self.shift, -self.shift), dims=(1, 2))
        x = window_reverse(self.attn(window_partition(x, self.window), self.attn_mask), self.window, hp, wp)
        if self.shift:
            x = torch.roll(x, shifts=(self.shift, self.shift), dims=(1, 2))
        return x[:, :h, :w]

    def forward(self, x: Tensor) -> Tensor:
        x = x + self.attention(self.norm1(x))
        x = x + self.mlp(self.norm2(x))
        if self.mode == "shift" and self.shift:
            # No reverse: the output keeps the shifted arrangement (the augmented feature).
            x = torch.roll(x, shifts=(-self.shift, -self.shift), dims=(1, 2))
        elif self.preceding_shifts and self.shift:
            # Reverse: back to the stage's original token order.
            back = self.preceding_shifts * self.shift
            x = torch.roll(x, shifts=(back, back), dims=(1, 2))
        return x


class PatchMerging(nn.Module):
    """Concatenate 2x2 neighbouring tokens: `(B, H, W, C)` -> `(B, ceil(H/2), ceil(W/2), 4C)`.

    The paper grows the dim 4x between stages (32 -> 128), so the projection keeps all 4C channels
    (Swin's PatchMerging reduces to 2C). Odd grids are zero-padded first.
    """

    def __init__(self, dim: int, out_dim: int, norm: str = "layer"):
        super().__init__()
        self.norm = token_norm(norm, 4 * dim)
        self.reduction = nn.Linear(4 * dim, out_dim, bias=False)

    def forward(self, x: Tensor) -> Tensor:
        _, h, w, _ = x.shape
        x = F.pad(x, (0, 0, 0, w % 2, 0, h % 2))
        x = torch.cat([x[:, 0::2, 0::2], x[:, 1::2, 0::2], x[:, 0::2, 1::2], x[:, 1::2, 1::2]], dim=-1)
        return self.reduction(self.norm(x))


def merged_grid(grid: tuple[int, int]) -> tuple[int, int]:
    return (grid[0] + 1) // 2, (grid[1] + 1) // 2


class SwinPlusBackbone(nn.Module):
    """Patch Encoder and the stages; returns every block's output.

    Input the preprocessed image `(B, C, H, W)` or its frames (`Image`). Output: one `(B, H_i, W_i, D_i)` per
    block, stage-major (for Table 3: three `(B, 14, 18, 32)` then three `(B, 7, 9, 128)`).
    """

    def __init__(
        self,
        in_channels: int,
        input_size: tuple[int, int],
        patch_size: tuple[int, int],
        embed_dims: tuple[int, ...],
        depths: tuple[int, ...],
        num_heads: tuple[int, ...],
        window: int,
        shift: int,
        mlp_ratio: float = 4.0,
        attn_dropout: float = 0.0,
        proj_dropout: float = 0.0,
        mask_value: float = -100.0,
        use_padding_mask: bool = True,
        block_order: str = "swinplus",
        patch_embedding: str = "conv",
        norm: str = "layer",
        patch_hidden: int = 0,
    ):
        super().__init__()
        if block_order not in ("swinplus", "swin"):
            raise ValueError(f"`block_order` must be 'swinplus' or 'swin', got {block_order!r}")
        if patch_embedding not in ("conv", "linear"):
            raise ValueError(f"`patch_embedding` must be 'conv' or 'linear', got {patch_embedding!r}")
        if patch_embedding == "conv":
            self.patch_encoder = PatchEncoder(in_channels, embed_dims[0], patch_size, norm, patch_hidden)
        else:
            self.patch_encoder = LinearPatchEmbedding(in_channels, embed_dims[0], patch_size, norm)
        grid = (input_size[0] // patch_size[0], input_size[1] // patch_size[1])
        self.grids: list[tuple[int, int]] = []
        self.merges = nn.ModuleList()
        self.stages = nn.ModuleList()
        for i, (dim, depth, heads) in enumerate(zip(embed_dims, depths, num_heads, strict=True)):
            if i > 0:
                self.merges.append(PatchMerging(embed_dims[i - 1], dim, norm))
                grid = merged_grid(grid)
            self.grids.append(grid)
            modes = block_modes(depth) if block_order == "swinplus" else swin_block_modes(depth)
            blocks = nn.ModuleList(
                SwinPlusBlock(
                    dim,
                    heads,
                    grid,
                    window,
                    shift,
                    mode,
                    mlp_ratio,
                    attn_dropout,
                    proj_dropout,
                    mask_value,
                    use_padding_mask,
                    preceding_shifts=modes[:k].count("shift"),
                    norm=norm,
                )
                for k, mode in enumerate(modes)
            )
            self.stages.append(blocks)
        self.out_dims = [dim for dim, depth in zip(embed_dims, depths, strict=True) for _ in range(depth)]
        self.out_grids = [g for g, depth in zip(self.grids, depths, strict=True) for _ in range(depth)]

    def forward(self, x: Image) -> list[Tensor]:
        """Every block's output, stage-major."""
        x = self.patch_encoder(x)
        outputs: list[Tensor] = []
        for i, stage in enumerate(self.stages):
            if i > 0:
                x = self.merges[i - 1](x)
            for block in stage:
                x = block(x)
                outputs.append(x)
        return outputs
