"""From the heads' logits to the press: the classes, which heads are read, how a class is chosen.

`choose` takes the argmax (or a draw from the softmax) of the combined logits. With a reverse margin
it adds hysteresis: a press that reverses the game's last one (LEFT after RIGHT, UP after DOWN) is
taken only when its logit beats the last press's by the margin, else the last press is kept. The
trace of a weak seed showed the policy flipping LEFT/RIGHT at p ~ 0.5 / 0.35 in emptied corridors
until a ghost came (docs/quality.md); a real escape has a clear margin.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

# Heads that `select_action` can read from: one of the six block heads, or the mean of their logits.
HEAD_CHOICES = ("mean", "first", "last", "0", "1", "2", "3", "4", "5")
# How `select_action` turns the chosen head's logits into a press: the most likely class, or a draw
# from their softmax (torch's generator, which lerobot-eval seeds with --seed).
ACTION_SELECTIONS = ("argmax", "sample")
OPPOSITE_NAMES = {"UP": "DOWN", "DOWN": "UP", "LEFT": "RIGHT", "RIGHT": "LEFT"}


def class_names(action: dict | None) -> list[str]:
    """The action set in class-index order, from a dataset's `action` feature spec (int64, shape (1,),
    `names`), with what is wrong with it where it is not one."""
    if action is None:
        raise ValueError("the dataset has no `action` feature")
    dtype = action.get("dtype")
    if dtype not in ("int64", "int32"):
        raise ValueError(f"swinplus needs an integer class-index `action` feature, got dtype {dtype!r}")
    if tuple(action.get("shape", ())) != (1,):
        raise ValueError(f"the `action` feature must have shape (1,), got {action.get('shape')}")
    names = action.get("names")
    if isinstance(names, dict):  # some datasets nest names per axis
        names = next(iter(names.values()))
    if not names:
        raise ValueError("the `action` feature needs `names` (the action set in class-index order)")
    return [str(n) for n in names]


def combine_heads(logits: list[Tensor], choice: str) -> Tensor:
    """The logits `(B, K)` that `select_action` uses: one head's, or the mean over all heads."""
    if choice == "mean":
        return torch.stack(logits).mean(0)
    if choice == "first":
        return logits[0]
    if choice == "last":
        return logits[-1]
    return logits[int(choice)]


def heads_used(choice: str, heads: int) -> int | None:
    """How many of the first heads `combine_heads(…, choice)` reads from, when it reads one early
    head (so the blocks after it need not run); None when it needs the last block."""
    if choice == "first":
        return 1
    if choice.isdigit() and int(choice) < heads - 1:
        return int(choice) + 1
    return None


def opposite_classes(names: Sequence[str]) -> Tensor:
    """`(K,)` int64: the class index of each class's opposite direction, -1 where it has none."""
    index = {n: i for i, n in enumerate(names)}
    return torch.tensor([index.get(OPPOSITE_NAMES.get(n, ""), -1) for n in names], dtype=torch.long)


def choose(
    logits: Tensor,
    selection: str,
    previous: Tensor | None = None,
    opposite: Tensor | None = None,
    margin: float = 0.0,
) -> Tensor:
    """`(B,)` int64 classes from `(B, K)` logits: argmax or a softmax draw (`selection`).

    With `margin` > 0 and the last presses `previous` `(B,)`: where the argmax is the opposite of the
    last press and beats it by less than `margin` in logit, the last press is kept.
    """
    if selection == "sample":
        return torch.distributions.Categorical(logits=logits).sample()
    choice = logits.argmax(-1)
    if margin <= 0 or previous is None or opposite is None or previous.shape != choice.shape:
        return choice
    reverses = opposite.to(choice.device)[previous] == choice
    lead = logits.gather(1, choice[:, None])[:, 0] - logits.gather(1, previous[:, None])[:, 0]
    return torch.where(reverses & (lead < margin), previous, choice)
