"""Weight-only int8 copies of linear layers, for inference at small batches on the CPU.

At batch 1 the action heads' first layers (six `[8064 -> 128]` matrices, 25 MB in fp32) are a
matrix-vector product each: the time goes to reading the weights, not to arithmetic
(docs/performance.md, Inference). An int8 copy with one scale per output row is a quarter of the
bytes; torch's `_weight_int8pack_mm` (the kernel of torchao's int8 weight-only path) multiplies bf16
activations by it and rescales.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn

# torch 2.11's CPU kernel reads the inner dimension in blocks of 16: with any other length it returns
# garbage or crashes, so both sides are zero-padded to a multiple.
K_BLOCK = 16


@torch.library.custom_op("swinplus::int8_weight_mm", mutates_args=())
def int8_weight_mm(x: Tensor, weight: Tensor, scale: Tensor) -> Tensor:
    """`x (B, K)` float32 times an int8 `weight (N, K + pad)` with row scales `scale (N,)` float32:
    `(B, N)` float32. An opaque op, so that torch.compile calls the kernel as it is (inductor's own
    lowering of `_weight_int8pack_mm` rejects an input it has fused, such as the padded one)."""
    x = F.pad(x, (0, weight.shape[1] - x.shape[1])).to(torch.bfloat16)
    return torch._weight_int8pack_mm(x, weight, scale.to(torch.bfloat16)).float()


@int8_weight_mm.register_fake
def _(x: Tensor, weight: Tensor, scale: Tensor) -> Tensor:
    return x.new_empty(x.shape[0], weight.shape[0])


class Int8Copy(nn.Module):
    """The int8 copy of one `nn.Linear`'s weight `(N, K)`: `int8 (N, K + pad)` and a scale per row `(N,)`.

    Non-persistent buffers: a checkpoint holds the trained fp32 weights only, and the copy is
    rebuilt from them whenever they have changed (a training step, a load, a move to a device).
    """

    def __init__(self, linear: nn.Linear) -> None:
        super().__init__()
        n, k = linear.weight.shape
        self.pad = -k % K_BLOCK
        self.register_buffer("weight", torch.zeros(n, k + self.pad, dtype=torch.int8), persistent=False)
        self.register_buffer("scale", torch.zeros(n), persistent=False)
        self._source: tuple[int, int] | None = None  # (data_ptr, version) of the weight last copied

    @torch.no_grad()
    def refresh(self, linear: nn.Linear) -> None:
        """Requantize `linear.weight` if it changed since the last copy (symmetric, per output row)."""
        w = linear.weight
        source = (w.data_ptr(), w._version)
        if source == self._source and self.weight.device == w.device:
            return
        scale = w.detach().abs().amax(dim=1).clamp_min(torch.finfo(torch.float32).tiny) / 127
        self.weight = F.pad(torch.round(w.detach() / scale[:, None]).to(torch.int8), (0, self.pad))
        self.scale = scale.float()
        self._source = source

    def forward(self, x: Tensor, bias: Tensor | None) -> Tensor:
        """`(B, K)` float -> `(B, N)` float32: `linear(x)` within the int8 rounding of the weights and
        the bf16 rounding of `x`."""
        y = int8_weight_mm(x.float(), self.weight, self.scale)
        return y if bias is None else y + bias
