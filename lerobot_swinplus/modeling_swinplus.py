"""The `swinplus` policy: Swin Transformer+ backbone + Action model (one head per block).

Head `k` (stage-major, k = 0..5 for Table 3) reads block k's output:
    k = 0 stage 1 (a) plain     k = 3 stage 2 (a) plain
    k = 1 stage 1 (b) shift     k = 4 stage 2 (b) shift
    k = 2 stage 1 (c) reverse   k = 5 stage 2 (c) reverse
The loss is Eq. 6: the sum of the heads' cross-entropies, weighted 1 for each stage's first block
and 1/sqrt(N) for the N = 4 augmented (shifted) ones. The paper writes Eq. 6 as a squared
difference but its text, which we follow, says categorical cross-entropy.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION
from torch import Tensor, nn

from .backbone_swinplus import SwinPlusBackbone
from .configuration_swinplus import SwinPlusConfig


class ActionHead(nn.Module):
    """MLP head on one block's tokens: `(B, H, W, C)` -> logits `(B, K)`.

    The tokens are flattened, not pooled: where an object sits matters for the action, and a
    head reading a shifted block then sees the objects rearranged, which is what makes the shift
    act as augmentation (a mean pool would be blind to the shift).
    """

    def __init__(self, dim: int, grid: tuple[int, int], hidden: int, num_classes: int, dropout: float):
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.mlp = nn.Sequential(
            nn.Dropout(dropout),
            nn.Linear(grid[0] * grid[1] * dim, hidden),
            nn.GELU(),
            nn.Dropout(dropout),
            nn.Linear(hidden, num_classes),
        )

    def forward(self, x: Tensor) -> Tensor:
        return self.mlp(self.norm(x).flatten(1))


class SwinPlusModel(nn.Module):
    """Backbone + Action model: preprocessed image `(B, 3, H, W)` -> list of logits `(B, K)`, one per block."""

    def __init__(self, config: SwinPlusConfig):
        super().__init__()
        self.backbone = SwinPlusBackbone(
            in_channels=config.in_channels,
            input_size=config.input_size,
            patch_size=config.patch_size,
            embed_dims=config.embed_dims,
            depths=config.depths,
            num_heads=config.num_heads,
            window=config.window_size,
            shift=config.effective_shift,
            mlp_ratio=config.mlp_ratio,
            attn_dropout=config.attn_dropout,
            mask_value=config.mask_value,
        )
        self.heads = nn.ModuleList(
            ActionHead(dim, grid, config.head_hidden_dim, config.num_classes, config.dropout)
            for dim, grid in zip(self.backbone.out_dims, self.backbone.out_grids, strict=True)
        )

    def forward(self, image: Tensor) -> list[Tensor]:
        return [head(f) for head, f in zip(self.heads, self.backbone(image), strict=True)]


def combine_heads(logits: list[Tensor], choice: str) -> Tensor:
    """The logits `(B, K)` that `select_action` uses: one head's, or the mean over all heads."""
    if choice == "mean":
        return torch.stack(logits).mean(0)
    if choice == "first":
        return logits[0]
    if choice == "last":
        return logits[-1]
    return logits[int(choice)]


class SwinPlusPolicy(PreTrainedPolicy):
    """Paper's model as a LeRobot policy. Input `observation.image` after the swinplus preprocessor
    (`(B, 3, 252, 234)` float); output one action class index per sample, `(B, 1)` int64."""

    config_class = SwinPlusConfig
    name = "swinplus"

    def __init__(self, config: SwinPlusConfig, **kwargs: Any):
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.model = SwinPlusModel(config)
        self.register_buffer("head_weights", torch.tensor(config.head_weights), persistent=False)

    def get_optim_params(self) -> Any:
        return self.parameters()

    def reset(self) -> None:
        """Single-frame policy: nothing to reset between episodes."""

    def head_logits(self, batch: dict[str, Tensor]) -> list[Tensor]:
        """Logits of every head, `num_block_outputs` tensors of shape `(B, K)`."""
        return self.model(batch[self.config.image_key])

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict[str, float]]:
        logits = self.head_logits(batch)
        target = batch[ACTION].reshape(-1).long()  # (B,): arrives as (B, 1) or (1, B)
        if target.numel() != logits[0].shape[0]:
            raise ValueError(f"expected one action per sample, got action shape {tuple(batch[ACTION].shape)}")
        per_head = torch.stack([F.cross_entropy(lg, target, reduction="none") for lg in logits])  # (heads, B)
        per_sample = (self.head_weights[:, None] * per_head).sum(0)  # (B,)
        info: dict[str, float] = {}
        with torch.no_grad():
            for k, lg in enumerate(logits):
                info[f"loss_h{k}"] = per_head[k].mean().item()
                info[f"acc_h{k}"] = (lg.argmax(-1) == target).float().mean().item()
            chosen = combine_heads(logits, self.config.inference_head)
            info["acc"] = (chosen.argmax(-1) == target).float().mean().item()
        if reduction == "none":
            return per_sample, info
        loss = per_sample.mean()
        info["loss_total"] = loss.item()
        return loss, info

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        """`(B, 1, 1)` int64: a chunk of one action."""
        return self.select_action(batch)[:, None]

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        """`(B, 1)` int64 class indices (argmax of `config.inference_head`'s logits)."""
        logits = combine_heads(self.head_logits(batch), self.config.inference_head)
        return logits.argmax(-1, keepdim=True)
