"""Plan one episode from a repaired trajectory: which rows become frames, with what labels.

Conventions (docs/dataset.md):
- With `stride` k, rows 0, k, 2k, ... are candidates; a candidate whose action is outside the
  kept set is dropped (`ActionSet`). The action of a kept row is its own row's action.
- Screen j was captured before action j, and the reward and terminal of row j+1 are its
  consequence. A kept row j therefore gets `next.reward` = the sum of the rewards of rows
  j+1 .. j+k (what happens until the next decision) and `next.done` = any terminal among them;
  the last row, which has no successor, keeps its own terminal.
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
        dropped_actions: `(18,)` int64, per ALE id, stride candidates dropped for their action.
        folded: kept frames whose FIRE variant was mapped to its direction.
        score: the episode's score, the sum of its (repaired) rewards.
    """

    traj_id: int
    rows: np.ndarray
    action: np.ndarray
    agc_action: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    n_rows: int
    dropped_stride: int
    dropped_actions: np.ndarray
    folded: int
    score: int

    def __len__(self) -> int:
        return len(self.rows)


def plan_episode(traj: Trajectory, actions: ActionSet, stride: int = 1) -> EpisodePlan:
    """The kept frames of `traj` and their labels (see the module docstring)."""
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    n = len(traj)
    cand = np.arange(0, n, stride, dtype=np.int64)
    cls = actions.map(traj.action[cand])
    keep = cls != DROPPED
    rows = cand[keep]

    # Window sums over rows j+1 .. min(j+stride, n-1) by prefix sums; the last row (empty window)
    # starts its window at itself so that it keeps its own terminal, with no reward.
    csum_r = np.concatenate([[0], np.cumsum(traj.reward)])
    csum_t = np.concatenate([[0], np.cumsum(traj.terminal.astype(np.int64))])
    hi = np.minimum(rows + stride, n - 1) + 1
    lo_r = rows + 1
    lo_t = np.minimum(rows + 1, n - 1)
    reward = (csum_r[hi] - csum_r[np.minimum(lo_r, hi)]).astype(np.float32)
    done = (csum_t[hi] - csum_t[lo_t]) > 0

    return EpisodePlan(
        traj_id=traj.traj_id,
        rows=rows,
        action=cls[keep],
        agc_action=traj.action[rows],
        reward=reward,
        done=done,
        n_rows=n,
        dropped_stride=n - len(cand),
        dropped_actions=np.bincount(traj.action[cand[~keep]], minlength=len(actions.table)),
        folded=int(actions.folded[traj.action[rows]].sum()),
        score=int(traj.reward.sum()),
    )
