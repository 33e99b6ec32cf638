"""The Decision Transformer backbone (Table 4's "Preprocessor + Decision Transformer + Action model").

Chen et al. 2021 for Atari: a GPT over the last K steps, each step three tokens
(return-to-go R, state s, action a), interleaved as R_1 s_1 a_1 ... R_K s_K; the action of step K
is what is predicted, so it is not an input. A causal mask lets every token see only tokens
before it. States are preprocessed frames encoded by the same conv Patch Encoder as Swin+
(a 14x18 x 32 token grid) flattened into one token; each step also gets a learned timestep
embedding (its position in the context).

Steps before the episode start (LeRobot pads them by repeating the first frame and flags them
`*_is_pad`) are replaced by learned pad tokens, so the model does not mistake the repeated frame
for a standing agent.

Output: one `(B, 1, 1, dim)` tensor per block, the block's output at the last state token, so the
Action model reads it like a 1x1 token grid.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from .backbone_vit import TransformerBlock
from .patch_embedding import PatchEncoder


class DecisionTransformerBackbone(nn.Module):
    def __init__(
        self,
        in_channels: int,
        input_size: tuple[int, int],
        patch_size: tuple[int, int],
        frame_dim: int,
        dim: int,
        depth: int,
        num_heads: int,
        context: int,
        num_actions: int,
        mlp_ratio: float = 4.0,
        attn_dropout: float = 0.0,
        norm: str = "layer",
    ):
        super().__init__()
        grid = (input_size[0] // patch_size[0], input_size[1] // patch_size[1])
        self.context = context
        # `norm`: the frame encoder's per-token norm; the GPT keeps its own LayerNorms.
        self.frame_encoder = PatchEncoder(in_channels, frame_dim, patch_size, norm)
        self.state_proj = nn.Linear(grid[0] * grid[1] * frame_dim, dim)
        self.return_embed = nn.Linear(1, dim)
        self.action_embed = nn.Embedding(num_actions, dim)
        self.timestep_embed = nn.Parameter(torch.zeros(1, context, dim))
        # One learned pad token per modality: R, s, a.
        self.pad_tokens = nn.Parameter(torch.zeros(3, dim))
        nn.init.trunc_normal_(self.timestep_embed, std=0.02)
        nn.init.trunc_normal_(self.pad_tokens, std=0.02)
        self.norm = nn.LayerNorm(dim)
        self.blocks = nn.ModuleList(
            TransformerBlock(dim, num_heads, mlp_ratio, attn_dropout, causal=True) for _ in range(depth)
        )
        self.out_dims = [dim] * depth
        self.out_grids = [(1, 1)] * depth

    def tokens(self, frames: Tensor, returns: Tensor, actions: Tensor, pad: Tensor) -> Tensor:
        """Interleaved `(B, 3K - 1, dim)` input tokens.

        Args:
            frames: `(B, K, C, H, W)` preprocessed frames, oldest first; the last is the current one.
            returns: `(B, K)` scaled returns-to-go.
            actions: `(B, K)` int64 actions taken at each step (the last one is ignored); -1 where the
                action is withheld (`dt_action_dropout`), which embeds as the action pad token.
            pad: `(B, K)` bool, True where the step lies before the episode start.
        """
        b, k = frames.shape[:2]
        if k != self.context:
            raise ValueError(f"expected a context of {self.context} frames, got {k}")
        s = self.state_proj(self.frame_encoder(frames.flatten(0, 1)).flatten(1)).view(b, k, -1)
        r = self.return_embed(returns[..., None].float())
        a = self.action_embed(actions.long().clamp_min(0))
        a = torch.where((actions < 0)[..., None], self.pad_tokens[2], a)
        step = torch.stack([r, s, a], dim=2)  # (B, K, 3, dim)
        step = torch.where(pad[:, :, None, None], self.pad_tokens, step) + self.timestep_embed[:, :, None]
        return self.norm(step.flatten(1, 2)[:, :-1])

    def state_outputs(self, frames: Tensor, returns: Tensor, actions: Tensor, pad: Tensor) -> list[Tensor]:
        """Every block's output at every state token, `depth` tensors of `(B, K, dim)`."""
        x = self.tokens(frames, returns, actions, pad)
        outputs = []
        for block in self.blocks:
            x = block(x)
            outputs.append(x[:, 1::3])  # s_k sits at position 3k + 1
        return outputs

    def forward(self, frames: Tensor, returns: Tensor, actions: Tensor, pad: Tensor) -> list[Tensor]:
        """One `(B, 1, 1, dim)` tensor per block: the output at the current (last) state token."""
        return [o[:, -1, None, None] for o in self.state_outputs(frames, returns, actions, pad)]
