"""How often a ghost on the board is missing from a two-frame policy's input, with and without pooling.

Ms. Pac-Man draws only some of its ghosts in each emulator frame. The expert plays (its games do not
depend on the pooling), the env keeps all four frames of every decision (`max_pool_frames=4`), and for
each pair of consecutive decisions this counts, per ghost, whether its exact colour is in:

* the two last frames (what a two-frame stack holds with `--env.max_pool_frames=1`);
* frames 3-4 of both decisions (the stack of two pooled screens, `max_pool_frames=2`);
* any of the eight frames (the ghost was drawn at all).

    HF_HUB_OFFLINE=1 .venv/bin/python bench/probe_ghost_visibility.py --seeds 500,501 --max-steps 1500

Prints one table (docs/env_and_expert.md, "Pooling frames").
"""

from __future__ import annotations

import argparse

import numpy as np

from lerobot_swinplus.game.expert.episodes import expert_actor, make_env, run_episode
from lerobot_swinplus.game.expert.planner import LookaheadPlanner

# The ghosts' colours on the board (rows 0-171: the maze, without the score line).
GHOSTS = {"red": (200, 72, 72), "orange": (180, 122, 48), "pink": (198, 89, 179), "cyan": (84, 184, 153)}
BOARD_ROWS = 172


def drawn(frame: np.ndarray) -> list[bool]:
    """Per ghost, whether its exact colour is on the board of one `(210, 160, 3)` frame."""
    board = frame[:BOARD_ROWS]
    return [bool((board == np.array(c, np.uint8)).all(-1).any()) for c in GHOSTS.values()]


def presence(seed: int, max_steps: int) -> np.ndarray:
    """`(decisions, 4 frames, 4 ghosts)` bool: which ghost each emulator frame of an expert game drew."""
    env = make_env(max_pool_frames=4)
    rows = []
    for _ in run_episode(env, expert_actor(LookaheadPlanner(), seed), seed, max_steps=max_steps):
        rows.append([drawn(f) for f in env._frames])  # the decision's four frames, oldest first
    env.close()
    return np.array(rows)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="500,501", help="expert games, comma-separated")
    p.add_argument("--max-steps", type=int, default=1500, help="decisions per game")
    args = p.parse_args()
    games = [presence(int(s), args.max_steps) for s in args.seeds.split(",")]
    # Pairs of consecutive decisions within a game: (now, before).
    now = np.concatenate([g[1:] for g in games])
    before = np.concatenate([g[:-1] for g in games])
    last = now[:, 3] | before[:, 3]
    pooled = now[:, 2:].any(1) | before[:, 2:].any(1)
    any_frame = now.any(1) | before.any(1)
    print(f"{len(now)} decision pairs, seeds {args.seeds}, up to {args.max_steps} decisions each\n")
    print("| ghost | " + " | ".join(GHOSTS) + " |")
    print("|---" * (len(GHOSTS) + 1) + "|")
    rows = {
        "drawn in none of the 8 frames": 1 - any_frame.mean(0),
        "missing from the stack of last frames (max_pool_frames=1)": 1 - last.mean(0),
        "missing from the stack of pooled frames (max_pool_frames=2)": 1 - pooled.mean(0),
    }
    for name, values in rows.items():
        print(f"| {name} | " + " | ".join(f"{v:.3f}" for v in values) + " |")
    for name, seen in (("last frames", last), ("pooled frames", pooled)):
        share = (any_frame & ~seen).mean(0) / any_frame.mean(0)
        print(
            f"| drawn, but missing from the stack of {name} | " + " | ".join(f"{v:.1%}" for v in share) + " |"
        )


if __name__ == "__main__":
    main()
