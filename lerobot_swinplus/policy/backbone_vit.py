"""The Vision Transformer backbone (Table 4's "Preprocessor + Vision Transformer + Action model").

The same patches as Swin+ (18x13 px -> a 14x18 grid on the 252x234 input), linearly embedded with
a learned position embedding, then `depth` pre-norm transformer blocks with global self-attention.
There is no class token: the Action model flattens each block's token grid, as it does for Swin+,
so every backbone is read the same way. Output: one `(B, 14, 18, dim)` tensor per block.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .patch_embedding import Image, LinearPatchEmbedding


class SelfAttention(nn.Module):
    """Multi-head self-attention over `(B, N, C)` tokens through fused SDPA (`causal` for GPT)."""

    def __init__(self, dim: int, num_heads: int, attn_dropout: float = 0.0, causal: bool = False):
        super().__init__()
        self.num_heads = num_heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)
        self.attn_dropout = attn_dropout
        self.causal = causal

    def forward(self, x: Tensor) -> Tensor:
        b, n, c = x.shape
        q, k, v = self.qkv(x).view(b, n, 3, self.num_heads, c // self.num_heads).permute(2, 0, 3, 1, 4)
        out = F.scaled_dot_product_attention(
            q, k, v, dropout_p=self.attn_dropout if self.training else 0.0, is_causal=self.causal
        )
        return self.proj(out.transpose(1, 2).reshape(b, n, c))


class TransformerBlock(nn.Module):
    """Pre-norm transformer block, `(B, N, C)` -> `(B, N, C)`."""

    def __init__(
        self,
        dim: int,
        num_heads: int,
        mlp_ratio: float = 4.0,
        attn_dropout: float = 0.0,
        proj_dropout: float = 0.0,
        causal: bool = False,
    ):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = SelfAttention(dim, num_heads, attn_dropout, causal)
        self.drop = nn.Dropout(proj_dropout)
        self.norm2 = nn.LayerNorm(dim)
        hidden = int(dim * mlp_ratio)
        self.mlp = nn.Sequential(
            nn.Linear(dim, hidden), nn.GELU(), nn.Dropout(proj_dropout), nn.Linear(hidden, dim)
        )

    def forward(self, x: Tensor) -> Tensor:
        x = x + self.drop(self.attn(self.norm1(x)))
        return x + self.drop(self.mlp(self.norm2(x)))


class ViTBackbone(nn.Module):
    """`(B, C, H, W)` preprocessed image (or its frames, `Image`) -> one `(B, H/ph, W/pw, dim)` tensor per
    block."""

    def __init__(
        self,
        in_channels: int,
        input_size: tuple[int, int],
        patch_size: tuple[int, int],
        dim: int,
        depth: int,
        num_heads: int,
        mlp_ratio: float = 4.0,
        attn_dropout: float = 0.0,
        norm: str = "layer",
    ):
        super().__init__()
        self.grid = (input_size[0] // patch_size[0], input_size[1] // patch_size[1])
        # `norm` is the patch embedding's per-token norm only: the blocks keep their pre-norm
        # LayerNorms, which normalise a branch's input and leave the residual stream's magnitudes.
        self.patch_embed = LinearPatchEmbedding(in_channels, dim, patch_size, norm)
        self.pos_embed = nn.Parameter(torch.zeros(1, self.grid[0] * self.grid[1], dim))
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        self.blocks = nn.ModuleList(
            TransformerBlock(dim, num_heads, mlp_ratio, attn_dropout) for _ in range(depth)
        )
        self.out_dims = [dim] * depth
        self.out_grids = [self.grid] * depth

    def forward(self, x: Image) -> list[Tensor]:
        """Every block's output."""
        tokens = self.patch_embed(x).flatten(1, 2) + self.pos_embed  # (B, N, dim)
        outputs = []
        for block in self.blocks:
            tokens = block(tokens)
            outputs.append(tokens.view(tokens.shape[0], *self.grid, -1))
        return outputs
