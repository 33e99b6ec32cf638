"""The Action model's head: one per backbone block, reading that block's tokens."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from .int8_weights import Int8Copy
from .patch_embedding import token_norm


class ActionHead(nn.Module):
    """MLP head on one block's tokens: `(B, H, W, C)` -> logits `(B, K)`.

    The tokens are flattened, not pooled: where an object sits matters for the action, and a
    head reading a shifted block then sees the objects rearranged, which is what makes the shift
    act as augmentation (a mean pool would be blind to the shift).
    """

    def __init__(
        self,
        dim: int,
        grid: tuple[int, int],
        hidden: int,
        num_classes: int,
        dropout: float,
        norm: str = "layer",
        int8: bool = False,
    ):
        super().__init__()
        self.norm = token_norm(norm, dim)
        self.mlp = nn.Sequential(
            nn.Dropout(dropout),
            nn.Linear(grid[0] * grid[1] * dim, hidden),
            nn.GELU(),
            nn.Dropout(dropout),
            nn.Linear(hidden, num_classes),
        )
        # `int8_heads`: in eval mode the first layer reads an int8 copy of its weight.
        self.int8 = Int8Copy(self.mlp[1]) if int8 else None

    def forward(self, x: Tensor) -> Tensor:
        z = self.norm(x).flatten(1)
        if self.int8 is None or self.training:
            return self.mlp(z)
        if not torch.compiler.is_compiling():
            # A compiled forward cannot rebuild the copy: the policy refreshes it before the call.
            self.int8.refresh(self.mlp[1])
        return self.mlp[2:](self.int8(z, self.mlp[1].bias))
