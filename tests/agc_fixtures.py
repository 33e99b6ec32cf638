"""Build Atari Grand Challenge (AGC) roots from real ALE frames of an AGC game, for tests.

`make_agc_root(tmp_path, n_traj=2, n_frames=30, dialect="v2", **quirks)` writes the exact release
layout (`trajectories/<game>/<N>.txt`, `screens/<game>/<N>/<k>.png`) and returns the root.
`source_of(root)` gives back what was written (rows and the 210x160 ALE frames), so a test can
compare a converted dataset with the source without re-reading it through the code under test.

Frames come from one deterministic ALE run of the game (`full_action_space=True`, so the env's
action index is the ALE action id that AGC stores), generated once per test session and sliced per
trajectory: every trajectory of a root gets different frames, so a mix-up between episodes or
frames cannot pass a bit-exact comparison by accident. Ms. Pac-Man's "player" presses mostly the
paper's four directions; in the other games it presses all 18 ids, each held for 4-6 frames (any 4
consecutive rows hold a stride-4 row, so the stride keeps nearly every press), in shuffled rounds.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dataset_tools.agc_layout import (
    AGC_GAMES,
    AGC_HEADER,
    AgcRow,
    format_rows,
    screens_dir,
    trajectory_path,
    write_screen,
    write_trajectory,
)

# NOOP frames skipped at the start. Ms. Pac-Man's opening tune lasts ~4 s during which the maze does
# not move, Space Invaders shows two screens for ~2 s: skip them so that consecutive fixture frames
# differ. Q*bert's 100 make its fixture player score within its first 130 frames.
_INTRO_FRAMES = {"mspacman": 260, "spaceinvaders": 130, "qbert": 100}
# ALE ids the fixture "player" presses, with weights: mostly the paper's four directions, plus
# FIRE variants (folded onto their direction), NOOP and diagonals (outside the default set).
_ACTION_IDS = np.array([2, 3, 4, 5, 10, 11, 12, 13, 0, 6, 7, 8, 9, 1])
_ACTION_WEIGHTS = np.array([6, 6, 6, 6, 1, 1, 1, 1, 2, 1, 1, 1, 1, 1], dtype=np.float64)
# The other games: every one of the 18 ids, held for 4-6 frames.
_ALL_IDS = np.arange(18)
_HOLDS = (4, 7)

# The score a quirky row gets, as seen in the real release.
ABSURD_SCORE = 1_650_000


@dataclass(frozen=True)
class SourceTrajectory:
    """What a fixture trajectory holds: its rows and one `(210, 160, 3)` uint8 ALE frame per screen."""

    traj_id: int
    rows: list[AgcRow]
    frames: list[np.ndarray]


_BUILT: dict[str, dict[int, SourceTrajectory]] = {}


def _presses(rng: np.random.Generator, game: str):
    """The fixture player's `(ale id, frames held)`, forever."""
    probs = _ACTION_WEIGHTS / _ACTION_WEIGHTS.sum()
    while True:
        if game == "mspacman":  # humans hold a direction for a while
            yield int(rng.choice(_ACTION_IDS, p=probs)), int(rng.integers(1, 6))
        else:
            for action in rng.permutation(_ALL_IDS):
                yield int(action), int(rng.integers(*_HOLDS))


@functools.lru_cache(maxsize=8)
def _frame_pool(n: int, seed: int = 0, game: str = "mspacman") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`n` consecutive frames of one ALE run: `(frames (n,210,160,3) uint8, actions (n,), rewards (n,))`.

    `actions[k]` is the ALE id applied after frame k was observed, `rewards[k]` the reward that
    step returned: exactly AGC's convention (screen k before action k, reward in row k+1).
    """
    import ale_py
    import gymnasium

    gymnasium.register_envs(ale_py)
    env = gymnasium.make(
        f"ALE/{AGC_GAMES[game]}-v5", frameskip=1, repeat_action_probability=0.0, full_action_space=True
    )
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    for _ in range(_INTRO_FRAMES.get(game, 0)):
        obs, *_ = env.step(0)
    frames = np.empty((n, 210, 160, 3), dtype=np.uint8)
    actions = np.empty(n, dtype=np.int64)
    rewards = np.empty(n, dtype=np.int64)
    presses = _presses(rng, game)
    action, hold = 0, 0
    for k in range(n):
        if hold == 0:
            action, hold = next(presses)
        hold -= 1
        frames[k] = obs
        actions[k] = action
        obs, reward, terminated, truncated, _ = env.step(action)
        rewards[k] = int(reward)
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return frames, actions, rewards


def frame_pool(n: int, game: str = "mspacman") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """At least `n` pool frames of `game` (rounded up so that a session builds a pool once or twice)."""
    size = max(512, -(-n // 512) * 512)
    return _frame_pool(size, 0, game)


def format_rows_spaced(traj_id: int, rows: list[AgcRow], dialect: str = "v1") -> str:
    """Trajectory text with the spaces the early release has (`frame, reward, ...`, `terminal, action`)."""
    lines = [f"db traj id : {traj_id}", AGC_HEADER.replace(",action", ", action")]
    for r in rows:
        term = bool(r.terminal) if dialect == "v1" else int(r.terminal)
        lines.append(f"{r.frame}, {r.reward}, {r.score}, {term}, {r.action}")
    return "\n".join(lines) + "\n"


def tall_screen(frame: np.ndarray) -> np.ndarray:
    """The 213-px v1 capture that the documented repair (crop 4 top, add 1 black bottom) maps to `frame`.

    ALE's last Ms. Pac-Man row is black, so dropping it and adding 4 non-black rows on top makes a
    capture whose repair is bit-exact.
    """
    assert frame.shape == (210, 160, 3) and not frame[-1].any()
    top = np.full((4, 160, 3), 97, dtype=np.uint8)  # arbitrary colour the crop must remove
    return np.concatenate([top, frame[:-1]], axis=0)


def make_agc_root(
    tmp_path: Path,
    n_traj: int = 2,
    n_frames: int = 30,
    dialect: str = "v2",
    *,
    game: str = "mspacman",
    ids: list[int] | None = None,
    terminal_last: bool = True,
    spaces: bool = False,
    tall_screens: bool = False,
    rows_without_screen: int = 0,
    negative_first_reward: bool = False,
    absurd_score: bool = False,
    zero_score: bool = False,
) -> Path:
    """Write an AGC root under `tmp_path / "agc"` and return it.

    Args:
        n_traj, n_frames: trajectories, and screens per trajectory.
        dialect: "v1" (True/False terminals) or "v2" (0/1).
        ids: trajectory ids (default 1..n_traj).
        terminal_last: mark the last row terminal (game over) rather than "player quit".
        spaces, tall_screens: v1 look: spaces around fields, 213x160 screens (all trajectories).
        rows_without_screen: quirk, trajectory index 0 gets this many extra rows with no screen.
        negative_first_reward: quirk, row 1 of trajectory 0 has a negative reward.
        absurd_score: quirk, a row in the middle of trajectory 0 records `ABSURD_SCORE`.
        zero_score: the last trajectory has no reward at all (final score 0, as in v1).
    """
    root = Path(tmp_path) / "agc"
    ids = list(ids) if ids is not None else list(range(1, n_traj + 1))
    assert len(ids) == n_traj
    frames, actions, rewards = frame_pool(n_traj * (n_frames + rows_without_screen + 1), game)
    built: dict[int, SourceTrajectory] = {}
    for t, traj_id in enumerate(ids):
        n_rows = n_frames + (rows_without_screen if t == 0 else 0)
        start = t * (n_frames + rows_without_screen + 1)
        rows: list[AgcRow] = []
        score = 0
        for k in range(n_rows):
            # Row k's reward is the consequence of action k-1 (the pool's reward of step k-1).
            reward = 0 if k == 0 or (zero_score and t == n_traj - 1) else int(rewards[start + k - 1])
            if t == 0 and negative_first_reward and k == 1:
                reward = -270
            score += reward
            rec_score = ABSURD_SCORE if (t == 0 and absurd_score and k == n_rows // 2) else score
            terminal = terminal_last and k == n_rows - 1
            rows.append(AgcRow(k, reward, rec_score, terminal, int(actions[start + k])))
        shots = [frames[start + k] for k in range(n_frames)]
        written = [tall_screen(f) for f in shots] if tall_screens else shots
        if spaces:
            sdir = screens_dir(root, game, traj_id)
            sdir.mkdir(parents=True, exist_ok=True)
            for k, screen in enumerate(written):
                write_screen(sdir / f"{k}.png", screen)
            tpath = trajectory_path(root, game, traj_id)
            tpath.parent.mkdir(parents=True, exist_ok=True)
            tpath.write_text(format_rows_spaced(traj_id, rows, dialect))
        else:
            write_trajectory(root, game, traj_id, rows[:n_frames], written, dialect=dialect)
            if n_rows > n_frames:  # rewrite the text with the rows that have no screen
                trajectory_path(root, game, traj_id).write_text(format_rows(traj_id, rows, dialect))
        built[traj_id] = SourceTrajectory(traj_id, rows, shots)
    _BUILT[str(root)] = built
    return root


def source_of(root: Path) -> dict[int, SourceTrajectory]:
    """The trajectories `make_agc_root` wrote under `root`, by id."""
    return _BUILT[str(Path(root))]
