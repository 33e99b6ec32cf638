"""The Atari Grand Challenge (AGC) on-disk layout: paths, action ids, and a trajectory writer.

    <root>/trajectories/<game>/<N>.txt
    <root>/screens/<game>/<N>/<k>.png

A trajectory file is a metadata line (`db traj id : N`), a header
(`frame,reward,score,terminal,action`) and one row per frame. v1 writes terminals as
`True`/`False` (and may put spaces around fields); v2 writes `0`/`1`. Screen `k` was captured
before action `k` was applied.

Beside the layout, the demonstration recorder (`lerobot_swinplus.game.recorder`) writes who pressed
what at each decision, `<root>/actors/<game>/<N>.csv` (`frame,actor,action,frozen`): `frozen` is 1
where no press could change the game (the row's action is then no label, and the converter drops the
frame whatever its press; older files without the column mark nothing).

The reader lives in `dataset_tools.agc_parser`; this module holds what the reader, the converter and
the recorder share: the vocabulary (ALE action ids, the paper's actions, the screen size, 60 Hz), the
paths, and the writers.
"""

from __future__ import annotations

import csv
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

# ALE's full 18-action set, indexed by ALE action id (the ids AGC stores).
ALE_ACTION_NAMES: tuple[str, ...] = (
    "NOOP",
    "FIRE",
    "UP",
    "RIGHT",
    "LEFT",
    "DOWN",
    "UPRIGHT",
    "UPLEFT",
    "DOWNRIGHT",
    "DOWNLEFT",
    "UPFIRE",
    "RIGHTFIRE",
    "LEFTFIRE",
    "DOWNFIRE",
    "UPRIGHTFIRE",
    "UPLEFTFIRE",
    "DOWNRIGHTFIRE",
    "DOWNLEFTFIRE",
)
ALE_ACTION_IDS: dict[str, int] = {name: i for i, name in enumerate(ALE_ACTION_NAMES)}

# The paper's action set for Ms. Pac-Man (Table 2), in class-index order.
PAPER_ACTIONS: tuple[str, ...] = ("UP", "RIGHT", "LEFT", "DOWN")

AGC_HEADER = "frame,reward,score,terminal,action"
ACTORS_HEADER = "frame,actor,action,frozen"
# AGC records every emulator frame of the 60 Hz console.
AGC_FPS = 60
SCREEN_HEIGHT, SCREEN_WIDTH = 210, 160

# AGC game folder name -> ALE/gymnasium game id.
AGC_GAMES: dict[str, str] = {
    "mspacman": "MsPacman",
    "spaceinvaders": "SpaceInvaders",
    "qbert": "Qbert",
    "revenge": "MontezumaRevenge",
    "pinball": "VideoPinball",
}


def trajectory_path(root: Path, game: str, traj_id: int) -> Path:
    return Path(root) / "trajectories" / game / f"{traj_id}.txt"


def screens_dir(root: Path, game: str, traj_id: int) -> Path:
    return Path(root) / "screens" / game / str(traj_id)


def existing_ids(root: Path, game: str) -> list[int]:
    """Ids of the finished trajectories (`<id>.txt`) already under `root`, ascending."""
    tdir = Path(root) / "trajectories" / game
    return sorted(int(p.stem) for p in tdir.glob("*.txt") if p.stem.isdigit()) if tdir.is_dir() else []


def actors_path(root: Path, game: str, traj_id: int) -> Path:
    """Who pressed what at each decision of a recorded trajectory (beside the AGC layout)."""
    return Path(root) / "actors" / game / f"{traj_id}.csv"


def read_actors(root: Path, game: str, traj_id: int) -> tuple[list[str], list[int]]:
    """`(actors, ale_actions)` per decision, as `record_episode` wrote them."""
    with open(actors_path(root, game, traj_id), newline="") as f:
        rows = list(csv.DictReader(f))
    return [r["actor"] for r in rows], [int(r["action"]) for r in rows]


def read_frozen(root: Path, game: str, traj_id: int) -> np.ndarray | None:
    """`(decisions,)` bool, the decisions the recorder marked frozen; None without an actors file, or
    one written before the column existed."""
    path = actors_path(root, game, traj_id)
    if not path.is_file():
        return None
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and "frozen" not in rows[0]:
        return None
    return np.array([r["frozen"] == "1" for r in rows], dtype=bool)


def write_actors(root: Path, game: str, traj_id: int, pressed: list[tuple[int, str, int, bool]]) -> None:
    """Write `(frame, actor, ale_action, frozen)` per decision, atomically (a `.partial` file, then a
    rename)."""
    path = actors_path(root, game, traj_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".csv.partial")
    with open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(ACTORS_HEADER.split(","))
        writer.writerows((frame, actor, action, int(frozen)) for frame, actor, action, frozen in pressed)
    os.replace(tmp, path)


def discard_trajectory(root: Path, game: str, traj_id: int) -> None:
    """Remove a trajectory's files and screens (an unfinished or replaced episode)."""
    tpath = trajectory_path(root, game, traj_id)
    tpath.unlink(missing_ok=True)
    tpath.with_suffix(".txt.partial").unlink(missing_ok=True)
    actors_path(root, game, traj_id).unlink(missing_ok=True)
    shutil.rmtree(screens_dir(root, game, traj_id), ignore_errors=True)


@dataclass(frozen=True)
class AgcRow:
    """One trajectory row: the frame number, the score change, running score, terminal, ALE action id."""

    frame: int
    reward: int
    score: int
    terminal: bool
    action: int


def format_rows(traj_id: int, rows: Sequence[AgcRow], dialect: str = "v2") -> str:
    """The text of a trajectory file in the given dialect (`v1`: True/False terminals, `v2`: 0/1)."""
    if dialect not in ("v1", "v2"):
        raise ValueError(f"dialect must be 'v1' or 'v2', got {dialect!r}")
    lines = [f"db traj id : {traj_id}", AGC_HEADER]
    for r in rows:
        term = str(bool(r.terminal)) if dialect == "v1" else str(int(r.terminal))
        lines.append(f"{r.frame},{r.reward},{r.score},{term},{r.action}")
    return "\n".join(lines) + "\n"


def write_screen(path: Path, rgb: np.ndarray) -> None:
    """Write an RGB `(H, W, 3)` uint8 screen as PNG (OpenCV stores BGR, hence the flip)."""
    if not cv2.imwrite(str(path), np.ascontiguousarray(rgb[..., ::-1])):
        raise OSError(f"could not write screen {path}")


def write_trajectory(
    root: Path,
    game: str,
    traj_id: int,
    rows: Sequence[AgcRow],
    screens: Sequence[np.ndarray],
    dialect: str = "v2",
) -> None:
    """Write one trajectory (text file + one PNG per row) in the AGC layout.

    The screens are written first and the trajectory file last, through a temporary name, so a
    reader never sees a trajectory file whose screens are incomplete.

    Args:
        rows: one `AgcRow` per frame.
        screens: one `(H, W, 3)` uint8 RGB screen per row (210x160 for v2, 213x160 allowed for v1).
    """
    root = Path(root)
    sdir = screens_dir(root, game, traj_id)
    sdir.mkdir(parents=True, exist_ok=True)
    for k, screen in enumerate(screens):
        write_screen(sdir / f"{k}.png", screen)
    write_trajectory_text(root, game, traj_id, rows, dialect)


def write_trajectory_text(
    root: Path, game: str, traj_id: int, rows: Sequence[AgcRow], dialect: str = "v2"
) -> Path:
    """Write only the trajectory file, through a temporary name, for writers that stream the screens.

    Call it after every screen of the trajectory is on disk: a reader takes the `.txt` to mean the
    trajectory is complete. Returns the path written.
    """
    tpath = trajectory_path(root, game, traj_id)
    tpath.parent.mkdir(parents=True, exist_ok=True)
    tmp = tpath.with_suffix(".txt.partial")
    tmp.write_text(format_rows(traj_id, rows, dialect))
    os.replace(tmp, tpath)
    return tpath
