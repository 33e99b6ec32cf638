"""The Action model's head: one per backbone block, reading that block's tokens."""

from __future__ import annotations

from torch import Tensor, nn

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

    def forward(self, x: Tensor) -> Tensor:
        return self.mlp(self.norm(x).flatten(1))
