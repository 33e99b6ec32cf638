"""Which episodes `agc-record` writes and how each one starts: the ids after those already on disk,
and each episode's no-op start, drawn from its seed."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dataset_tools.agc_layout import existing_ids

DEFAULT_NOOP_MAX = 30
ALL_PHASES = (0, 1, 2, 3)


def plan_ids(root: Path, game: str, episodes: int, first_id: int | None, overwrite: bool) -> list[int]:
    """The ids to record: `first_id ...`, or after the largest existing id; refuses to overwrite.

    Raises:
        FileExistsError: a planned id already has a trajectory and `overwrite` is False.
    """
    have = existing_ids(root, game)
    start = first_id if first_id is not None else (have[-1] + 1 if have else 0)
    if start < 0:
        raise ValueError(f"--first-id must be >= 0, got {start}")
    ids = list(range(start, start + episodes))
    clash = sorted(set(ids) & set(have))
    if clash and not overwrite:
        raise FileExistsError(
            f"trajectories {clash} already exist under {root}; pass --overwrite to replace them, "
            "or leave out --first-id to append after the last id"
        )
    return ids


def noop_frames_for(seed: int, noop_max: int, phases: Sequence[int] = ALL_PHASES) -> int:
    """The length of episode `seed`'s no-op start: 0..noop_max emulator frames, drawn from `seed`
    among the lengths whose remainder mod 4 is in `phases`.

    The Ms. Pac-Man intro ignores every input, so a no-op start changes one thing only: where the
    4-frame decisions fall in the game's frames, its phase (starts k and k + 4 give the same screens,
    one decision apart). Episodes of different phases never show the same screen; the main job
    records its held-out episode in a phase that no training episode uses.
    """
    choices = [k for k in range(noop_max + 1) if k % 4 in phases]
    if not choices:
        raise ValueError(f"no no-op start of 0..{noop_max} frames has a phase in {list(phases)}")
    return int(choices[np.random.default_rng([seed, 0]).integers(len(choices))])
