"""Learning from the expert's press values, not only its press (`--policy.distill_mix`).

Policy distillation (Rusu et al. 2016, "Policy Distillation") trains a student on its teacher's
action values, softened into a distribution: the KL divergence to `softmax(values / tau)`. Our
teacher is the Ms. Pac-Man planner, which values every press at every decision (`agc-record` writes
them, `agc-to-lerobot` carries them into the dataset as `VALUES_KEY`). Equal values are exact ties
(the planner's tie-breaks are not in them), so the target gives equal presses equal mass where the
one-hot label is a coin flip, and a press worth a death (-10,000) none at all.

Each head's loss is `(1 - mix) * CE(label) + mix * KL(target || softmax(logits))`; the heads are then
weighted by Eq. 6 as before, so `mix = 0` is the plain cross-entropy.

lerobot's processors drop batch keys they do not know (`batch_to_transition`). `to_transition`
keeps `VALUES_KEY` as complementary data: the swinplus preprocessor that lerobot-train builds for a
new policy uses it. A preprocessor loaded from a checkpoint (`--policy.path`, `--resume`) is built by
lerobot with its own converter and drops the values; `require_values` says so.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from lerobot.processor import EnvTransition, TransitionKey, batch_to_transition
from torch import Tensor

# The dataset feature of the expert's values (`dataset_tools.agc_values.VALUES_FEATURE`).
VALUES_KEY = "expert.press_values"


def to_transition(batch: dict[str, Any]) -> EnvTransition:
    """lerobot's `batch_to_transition`, keeping `VALUES_KEY` as complementary data (then moved to the
    device with the rest, and put back into the batch by `transition_to_batch`)."""
    transition = batch_to_transition(batch)
    if VALUES_KEY in batch:
        extra = transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}
        transition[TransitionKey.COMPLEMENTARY_DATA] = {**extra, VALUES_KEY: batch[VALUES_KEY]}
    return transition


def require_values(batch: dict[str, Any], mix: float, n: int, k: int) -> Tensor:
    """The batch's values as `(n, k)`; a ValueError that says why when they are missing or misshapen."""
    values = batch.get(VALUES_KEY)
    if values is None:
        raise ValueError(
            f"`distill_mix`={mix} trains on the expert's values, the dataset feature `{VALUES_KEY}`, and "
            "this batch has none: record with agc-record (Ms. Pac-Man's planner writes them) and convert "
            "with agc-to-lerobot, or set distill_mix=0. A preprocessor loaded from a checkpoint "
            "(--policy.path, --resume) drops the values: train a new policy"
        )
    if values.numel() != n * k:
        raise ValueError(f"`{VALUES_KEY}` must be ({n}, {k}) for {k} classes, got {tuple(values.shape)}")
    return values.reshape(n, k)


def value_targets(values: Tensor, temperature: float) -> Tensor:
    """`(B, K)` values -> `(B, K)` float32 `softmax(values / temperature)`: equal values, equal mass."""
    return torch.softmax(values.float() / temperature, dim=-1)


def head_losses(logits: list[Tensor], target: Tensor, soft: Tensor | None, mix: float) -> Tensor:
    """`(heads, B)`: each head's `(1 - mix) * CE(logits, target) + mix * KL(soft || softmax(logits))`.

    Args:
        logits: one `(B, K)` float tensor per head.
        target: `(B,)` int64 labels.
        soft: `(B, K)` target distributions (`value_targets`); only read when `mix > 0`.
        mix: the KL's share, in [0, 1].
    """
    ce = torch.stack([F.cross_entropy(lg, target, reduction="none") for lg in logits])
    if mix == 0.0:
        return ce
    assert soft is not None, "a mix above 0 needs the target distribution"
    kl = torch.stack([F.kl_div(F.log_softmax(lg, -1), soft, reduction="none").sum(-1) for lg in logits])
    return (1.0 - mix) * ce + mix * kl
