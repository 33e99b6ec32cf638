"""Plan one episode from a repaired trajectory: which rows become frames, with what labels.

Conventions (docs/dataset.md):
- With `stride` k, rows 0, k, 2k, ... are candidates; a candidate the recorder marked frozen (no
  press could change the game, `agc_layout.read_frozen`) is dropped, and so is one whose press the
  kept set cannot express (`ActionSet`). The action of a kept row is its own row's press, labelled.
- Screen j was captured before action j, and the reward and terminal of row j+1 are its
  consequence. A kept row j stands for everything until the next kept row j': its `next.reward` is
  the sum of the rewards of rows j+1 .. j' and its `next.done` is any terminal among them. Rows
  skipped by the stride and dropped rows thus hand their reward and terminal to the kept row before
  them; the last kept row takes everything to the end of the trajectory, and the first kept row
  also takes the rows before it (no game scores there in practice), so an episode's rewards sum to
  its score.
- The last frame of every episode has `next.done` True: an episode ends there, at a game over (the
  release's terminal, handed to it from a dropped last row if need be) or where the player quit or
  the file was cut (a truncation, which LeRobot's single `next.done` cannot tell apart).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dataset_tools.agc_actions import DROPPED, ActionSet
from dataset_tools.agc_parser import Trajectory


@dataclass(frozen=True)
class EpisodePlan:
    """The frames one trajectory contributes; every array has shape `(m,)`, m = kept frames.

    Attributes:
        rows: int64 kept row indices (= AGC frame numbers, = screen numbers).
        action: int64 class index into the kept action set.
        agc_action: int64 source ALE action id.
        reward: float32 `next.reward`; done: bool `next.done`.
        n_rows: rows of the (repaired) trajectory.
        dropped_stride: rows skipped by the stride.
        dropped_frozen: stride candidates dropped as frozen boards.
        presses: `(18,)` int64, per ALE id, the stride candidates with that press.
        dropped_actions: `(18,)` int64, per ALE id, stride candidates dropped for their press.
        mapped: kept frames whose press was labelled with another class (`ActionSet.mapped`).
        score: the episode's score, the sum of its (repaired) rewards.
        values: `(m, n_classes)` float32, the expert's value of every class at each kept frame
            (`agc_values`), NaN where its file has none; None without a values file.
    """

    traj_id: int
    rows: np.ndarray
    action: np.ndarray
    agc_action: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    n_rows: int
    dropped_stride: int
    dropped_frozen: int
    presses: np.ndarray
    dropped_actions: np.ndarray
    mapped: int
    score: int
    values: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.rows)


def plan_episode(
    traj: Trajectory,
    actions: ActionSet,
    stride: int = 1,
    frozen: np.ndarray | None = None,
    values: np.ndarray | None = None,
) -> EpisodePlan:
    """The kept frames of `traj` and their labels (see the module docstring); `frozen[k]` marks row k
    a frozen board. Rows past the end of `frozen` were no decision (the recorder's last row holds the
    final state, where nobody pressed) and count as frozen. `values` `(rows, n_classes)`: the expert's
    values per row, kept for the kept rows."""
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    n = len(traj)
    cand = np.arange(0, n, stride, dtype=np.int64)
    is_frozen = np.zeros(len(cand), bool)
    if frozen is not None:
        inside = cand < len(frozen)
        is_frozen[inside] = frozen[cand[inside]]
        is_frozen[~inside] = True
    cls = actions.map(traj.action[cand])
    # Counted per press below only where the press itself is outside the set.
    outside = (cls == DROPPED) & ~is_frozen
    keep = (cls != DROPPED) & ~is_frozen
    rows = cand[keep]

    # Kept row i owns rows rows[i]+1 .. rows[i+1] (the last one: to n-1; the first one also rows 0 ..
    # rows[0]), summed by prefix sums.
    lo = rows + 1
    lo[:1] = 0
    hi = np.concatenate([rows[1:], [n - 1]])[: len(rows)] + 1
    csum_r = np.concatenate([[0], np.cumsum(traj.reward)])
    csum_t = np.concatenate([[0], np.cumsum(traj.terminal.astype(np.int64))])
    reward = (csum_r[hi] - csum_r[lo]).astype(np.float32)
    done = (csum_t[hi] - csum_t[lo]) > 0
    done[-1:] = True  # the episode ends here

    n_ids = len(actions.table)
    return EpisodePlan(
        traj_id=traj.traj_id,
        rows=rows,
        action=cls[keep],
        agc_action=traj.action[rows],
        reward=reward,
        done=done,
        n_rows=n,
        dropped_stride=n - len(cand),
        dropped_frozen=int(is_frozen.sum()),
        presses=np.bincount(traj.action[cand[~is_frozen]], minlength=n_ids),
        dropped_actions=np.bincount(traj.action[cand[outside]], minlength=n_ids),
        mapped=int(actions.mapped[traj.action[rows]].sum()),
        score=int(traj.reward.sum()),
        values=None if values is None else values[rows],
    )
