"""From the heads' logits to the press: the classes, the mean of the heads, how a class is chosen."""

from __future__ import annotations

import torch
from torch import Tensor

# How `select_action` turns the heads' mean logits into a press: the most likely class, or a draw
# from their softmax (torch's generator, which lerobot-eval seeds with --seed).
ACTION_SELECTIONS = ("argmax", "sample")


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


def mean_logits(logits: list[Tensor]) -> Tensor:
    """`(B, K)`: the mean of the heads' logits, each `(B, K)`; what `select_action` reads. (Reading one
    head, the first, the last or stage 1's last alone, played worse: docs/quality.md rows 6a, 54.)"""
    return torch.stack(logits).mean(0)


def choose(logits: Tensor, selection: str) -> Tensor:
    """`(B,)` int64 classes from `(B, K)` logits: their argmax, or a draw from their softmax."""
    if selection == "sample":
        return torch.distributions.Categorical(logits=logits).sample()
    return logits.argmax(-1)
