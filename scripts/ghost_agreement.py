"""On-policy agreement with the expert, binned by how near the nearest ghost is, read from the screens
of an on-policy recording (the main job's `onpolicy/` folder: the policy pressed, the expert labelled).

    .venv/bin/python scripts/ghost_agreement.py runs/main/onpolicy

Positions come from the screens' colours (ALE's Ms. Pac-Man palette), not the RAM, so the script
reads any AGC-layout recording with an actors file. The console draws only some ghosts on each frame
(flicker), so a state's ghosts are those drawn on its screen or the one before. Frightened ghosts
(blue) are left out: they are no danger. States with a NOOP label (frozen boards) are left out, as in
the job's agreement figure.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dataset_tools.agc_layout import existing_ids, read_actors, screens_dir, trajectory_path
from dataset_tools.agc_parser import read_trajectory
from dataset_tools.agc_screens import read_screen

PLAYER = (210, 164, 74)
GHOSTS = ((200, 72, 72), (84, 184, 153), (198, 89, 179), (180, 122, 48))
PLAYFIELD_ROWS = 172  # below: score, lives, fruit
BINS = (0, 15, 30, 50, 80, 400)  # Manhattan distance in screen pixels (a corridor is ~8-12 wide)


def pixels_of(screen: np.ndarray, colours: tuple[tuple[int, int, int], ...]) -> np.ndarray:
    """`(N, 2)` (row, col) of the playfield pixels of `screen` `(H, W, 3)` in any of `colours`."""
    field = screen[:PLAYFIELD_ROWS]
    hit = np.zeros(field.shape[:2], bool)
    for c in colours:
        hit |= (field == c).all(-1)
    return np.argwhere(hit)


def states(root: Path, game: str) -> np.ndarray:
    """`(N, 2)`: per labelled state with the player and a ghost on screen, the nearest ghost's distance
    from the player's centre and whether the press equalled the label (1.0 / 0.0)."""
    out = []
    for traj_id in existing_ids(root, game):
        labels = read_trajectory(trajectory_path(root, game, traj_id)).action
        _, pressed = read_actors(root, game, traj_id)
        before = np.zeros((0, 2), int)
        for k, (press, label) in enumerate(zip(pressed, labels, strict=False)):
            screen = read_screen(screens_dir(root, game, traj_id) / f"{k}.png")
            ghosts, player = pixels_of(screen, GHOSTS), pixels_of(screen, (PLAYER,))
            near = np.concatenate([ghosts, before])
            before = ghosts
            if label == 0 or not len(player) or not len(near):
                continue
            distance = np.abs(near - player.mean(0)).sum(1).min()
            out.append((distance, float(press == label)))
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("recording", type=Path, help="an AGC-layout root with actors/ (agc-record --policy)")
    parser.add_argument("--game", default="mspacman")
    args = parser.parse_args()
    rows = states(args.recording, args.game)
    print(f"{len(rows)} labelled states, agreement {rows[:, 1].mean():.3f}")
    for lo, hi in zip(BINS[:-1], BINS[1:], strict=True):
        m = (rows[:, 0] >= lo) & (rows[:, 0] < hi)
        print(
            f"nearest ghost {lo:3d}-{hi:3d} px: {m.sum():5d} states ({m.mean():4.0%}), agreement {rows[m, 1].mean():.3f}"
        )


if __name__ == "__main__":
    main()
