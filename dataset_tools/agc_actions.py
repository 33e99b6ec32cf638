"""The kept action set: which ALE action ids become which class index, and which are dropped.

Rule (docs/dataset.md): an ALE action whose name is in the kept set maps to its index. A FIRE
variant whose name is not in the set maps to its direction if that is (`UPFIRE` -> `UP`,
`FIRE` -> `NOOP`): FIRE does nothing in Ms. Pac-Man, so the human meant the direction. Any other
action (NOOP, diagonals with the default set) is outside the set and its frame is dropped: there
is no faithful way to map "no input" or "up-left" onto one of four directions, and the paper's
dataset holds only frames labelled with its four actions (Table 2).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dataset_tools.agc_errors import AgcInputError
from dataset_tools.agc_layout import ALE_ACTION_IDS, ALE_ACTION_NAMES

DROPPED = -1


def _fire_base(name: str) -> str | None:
    """The direction a FIRE variant means (`UPFIRE` -> `UP`, `FIRE` -> `NOOP`), or None."""
    if name == "FIRE":
        return "NOOP"
    return name[: -len("FIRE")] if name.endswith("FIRE") else None


class ActionSet:
    """A kept action set in class-index order, and the ALE id -> class index table.

    Attributes:
        names: the kept ALE action names; `names[i]` is class `i`.
        table: `(18,)` int64, class index per ALE id, `DROPPED` (-1) for ids outside the set.
        folded: `(18,)` bool, True for ALE ids kept by mapping a FIRE variant to its direction.
    """

    def __init__(self, names: Sequence[str]):
        names = [n.strip().upper() for n in names]
        if not names:
            raise AgcInputError("the action set is empty")
        unknown = [n for n in names if n not in ALE_ACTION_IDS]
        if unknown:
            raise AgcInputError(
                f"unknown action name(s) {', '.join(unknown)}; ALE names: {', '.join(ALE_ACTION_NAMES)}"
            )
        if len(set(names)) != len(names):
            raise AgcInputError(f"action set {','.join(names)} repeats a name")
        self.names: tuple[str, ...] = tuple(names)
        index = {n: i for i, n in enumerate(names)}
        self.table = np.full(len(ALE_ACTION_NAMES), DROPPED, dtype=np.int64)
        self.folded = np.zeros(len(ALE_ACTION_NAMES), dtype=bool)
        for ale_id, name in enumerate(ALE_ACTION_NAMES):
            if name in index:
                self.table[ale_id] = index[name]
            elif (base := _fire_base(name)) is not None and base in index:
                self.table[ale_id] = index[base]
                self.folded[ale_id] = True

    def __len__(self) -> int:
        return len(self.names)

    def map(self, ale_actions: np.ndarray) -> np.ndarray:
        """Class indices for `(n,)` ALE ids: `(n,)` int64, `DROPPED` where outside the set."""
        return self.table[ale_actions]
