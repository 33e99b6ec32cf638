"""How much recorded AGC trajectories repeat each other, screen for screen.

The game is deterministic: an expert that always breaks ties the same way replays one episode under
every seed. These measures say whether recorded episodes really differ, counting only the decisions
that become training frames (rows whose action is not NOOP):

* `common_prefix(a, b)`: how many of those decisions two trajectories share from the start;
* `repeated_screens(held, train)`: how many of the held-out trajectories' decisions show a screen that
  some training decision also shows (a held-out frame that is also a training frame).

Screens are compared by the bytes of their PNG files, which `agc-record` writes deterministically.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path

from dataset_tools.agc_layout import ALE_ACTION_IDS, existing_ids, screens_dir, trajectory_path
from dataset_tools.agc_parser import read_trajectory

NOOP = ALE_ACTION_IDS["NOOP"]


def labelled_screen_hashes(root: Path, game: str, traj_id: int) -> list[bytes]:
    """Digests of the screens of a trajectory's labelled (non-NOOP) decisions, in order."""
    traj = read_trajectory(trajectory_path(root, game, traj_id))
    sdir = screens_dir(root, game, traj_id)
    return [
        hashlib.blake2b((sdir / f"{k}.png").read_bytes(), digest_size=16).digest()
        for k, action in enumerate(traj.action)
        if action != NOOP
    ]


def common_prefix(a: list[bytes], b: list[bytes]) -> int:
    """The number of leading decisions two trajectories share."""
    n = 0
    for x, y in zip(a, b, strict=False):
        if x != y:
            break
        n += 1
    return n


def max_common_prefix(root: Path, game: str, ids: Iterable[int]) -> int:
    """The longest common prefix over all pairs of trajectories `ids` under `root`."""
    hashes = [labelled_screen_hashes(root, game, i) for i in ids]
    return max(
        (common_prefix(hashes[i], hashes[j]) for i in range(len(hashes)) for j in range(i + 1, len(hashes))),
        default=0,
    )


def repeated_screens(held: Path, train: Path, game: str) -> tuple[int, int]:
    """`(repeated, total)`: held-out labelled decisions whose screen is also a training decision's."""
    seen = {h for i in existing_ids(train, game) for h in labelled_screen_hashes(train, game, i)}
    held_hashes = [h for i in existing_ids(held, game) for h in labelled_screen_hashes(held, game, i)]
    return sum(h in seen for h in held_hashes), len(held_hashes)
