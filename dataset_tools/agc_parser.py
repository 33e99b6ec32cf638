"""Read AGC trajectory files and screen folders (both dialects) and repair the release's known quirks.

A trajectory file (see `dataset_tools.agc_layout`) is read into a `Trajectory` of numpy columns.
Both dialects are accepted without a flag: v1 (`True`/`False` terminals, spaces around fields,
header `frame,reward,score,terminal, action`) and v2 (`0`/`1`). Anything else is an
`AgcFormatError` naming the file and line.

`repair_trajectory` then applies the documented repairs for the quirks the real release has
(docs/dataset.md): rows without a screen are truncated, negative rewards are zeroed, rewards of
rows with an absurd running score are zeroed. Each repair is counted; `strict=True` turns them
into errors instead.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dataset_tools.agc_errors import AgcFormatError
from dataset_tools.agc_layout import AGC_HEADER, ALE_ACTION_NAMES, AgcRow

_META_RE = re.compile(r"^\s*db\s*traj\s*id\s*:\s*(\d+)", re.IGNORECASE)
_SCREEN_RE = re.compile(r"^(\d+)\.png$")
# Terminal tokens: v1 writes Python bools, v2 writes ints.
_V1_TERMINALS = {"True": True, "False": False, "true": True, "false": False}
_V2_TERMINALS = {"1": True, "0": False}
_N_ACTIONS = len(ALE_ACTION_NAMES)

# A running score at or above this cannot be shown by the 6-digit counters of the AGC games, so a
# row recording one is a logging error (the release has e.g. 1,650,000 in Ms. Pac-Man).
ABSURD_SCORE = 1_000_000


@dataclass(frozen=True)
class Trajectory:
    """One parsed trajectory file: `n` rows as numpy columns, all of shape `(n,)`.

    Attributes:
        path: the `.txt` file read.
        traj_id: the id in the file name (`<N>.txt`), which names the screens folder.
        meta_id: the `db traj id` of line 1.
        dialect: "v1" if terminals are written `True`/`False`, else "v2".
        frame, reward, score, action: int64; terminal: bool.
        lineno: int64, the 1-based file line of each row (for error messages).
    """

    path: Path
    traj_id: int
    meta_id: int
    dialect: str
    frame: np.ndarray
    reward: np.ndarray
    score: np.ndarray
    terminal: np.ndarray
    action: np.ndarray
    lineno: np.ndarray

    def __len__(self) -> int:
        return len(self.frame)

    def rows(self) -> list[AgcRow]:
        return [
            AgcRow(int(f), int(r), int(s), bool(t), int(a))
            for f, r, s, t, a in zip(
                self.frame, self.reward, self.score, self.terminal, self.action, strict=True
            )
        ]

    def head(self, n: int) -> Trajectory:
        """The first `n` rows."""
        return replace(
            self,
            **{k: getattr(self, k)[:n] for k in ("frame", "reward", "score", "terminal", "action", "lineno")},
        )


def _clip(text: str, n: int = 60) -> str:
    text = text.rstrip("\r\n")
    return repr(text if len(text) <= n else text[:n] + "...")


def parse_trajectory_text(text: str, path: Path | str, traj_id: int) -> Trajectory:
    """Parse the text of a trajectory file.

    Rows must number frames 0, 1, 2, ... in order: a gap is a missing row, which is an error (the
    screen of row k is `k.png`, so a missing row would shift every later action by a frame).

    Raises:
        AgcFormatError: a malformed metadata line, header or row, an unknown action id, a frame
            out of sequence, or no rows; the message names `path` and the line.
    """
    path = Path(path)
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise AgcFormatError("empty trajectory file (expected 'db traj id : <N>' on line 1)", path, 1)
    meta = _META_RE.match(lines[0])
    if meta is None:
        raise AgcFormatError(f"expected metadata 'db traj id : <N>', got {_clip(lines[0])}", path, 1)
    if len(lines) < 2:
        raise AgcFormatError(f"missing header (expected {AGC_HEADER!r})", path, 2)
    # v1 headers may have spaces (`terminal, action`): compare without whitespace.
    if "".join(lines[1].split()).lower() != AGC_HEADER:
        raise AgcFormatError(f"header {_clip(lines[1])} is not {AGC_HEADER!r}", path, 2)

    n_max = len(lines) - 2
    frame = np.empty(n_max, dtype=np.int64)
    reward = np.empty(n_max, dtype=np.int64)
    score = np.empty(n_max, dtype=np.int64)
    terminal = np.empty(n_max, dtype=bool)
    action = np.empty(n_max, dtype=np.int64)
    lineno = np.empty(n_max, dtype=np.int64)
    n = 0
    v1 = False
    for ln, line in enumerate(lines[2:], start=3):
        parts = line.split(",")
        if len(parts) != 5:
            if not line.strip():  # blank lines (e.g. trailing) carry nothing
                continue
            raise AgcFormatError(
                f"row {_clip(line)} has {len(parts)} fields, expected 5 ({AGC_HEADER})", path, ln
            )
        try:
            f, r, s, a = int(parts[0]), int(parts[1]), int(parts[2]), int(parts[4])
        except ValueError:
            bad = next(
                name
                for name, p in zip(("frame", "reward", "score", "", "action"), parts, strict=True)
                if name and not _is_int(p)
            )
            raise AgcFormatError(f"row {_clip(line)}: {bad} is not an integer", path, ln) from None
        tok = parts[3].strip()
        if tok in _V2_TERMINALS:
            t = _V2_TERMINALS[tok]
        elif tok in _V1_TERMINALS:
            t, v1 = _V1_TERMINALS[tok], True
        else:
            raise AgcFormatError(
                f"row {_clip(line)}: terminal {tok!r} is none of 0, 1, True, False", path, ln
            )
        if f != n:
            what = "repeated or out-of-order row" if f < n else f"missing row(s) {n}..{f - 1}"
            raise AgcFormatError(f"frame {f} where frame {n} was expected ({what})", path, ln)
        if not 0 <= a < _N_ACTIONS:
            raise AgcFormatError(f"unknown action id {a} (ALE action ids are 0..{_N_ACTIONS - 1})", path, ln)
        frame[n], reward[n], score[n], terminal[n], action[n], lineno[n] = f, r, s, t, a, ln
        n += 1
    if n == 0:
        raise AgcFormatError("trajectory has a header but no rows", path, len(lines) + 1)
    return Trajectory(
        path=path,
        traj_id=traj_id,
        meta_id=int(meta.group(1)),
        dialect="v1" if v1 else "v2",
        frame=frame[:n],
        reward=reward[:n],
        score=score[:n],
        terminal=terminal[:n],
        action=action[:n],
        lineno=lineno[:n],
    )


def _is_int(text: str) -> bool:
    try:
        int(text)
    except ValueError:
        return False
    return True


def read_trajectory(path: Path) -> Trajectory:
    """Read and parse `<root>/trajectories/<game>/<N>.txt` (see `parse_trajectory_text`)."""
    path = Path(path)
    try:
        traj_id = int(path.stem)
    except ValueError:
        raise AgcFormatError("trajectory file name is not '<integer>.txt'", path) from None
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise AgcFormatError(f"not a text file ({e.reason} at byte {e.start})", path) from None
    except OSError as e:
        raise AgcFormatError(f"cannot read trajectory file: {e.strerror}", path) from None
    return parse_trajectory_text(text, path, traj_id)


def count_screens(screens_dir: Path) -> int:
    """The number of screens `0.png .. m-1.png` in a trajectory's screens folder.

    Files that are not `<k>.png` are ignored.

    Raises:
        AgcFormatError: the folder is missing, or a screen is missing below the highest one (a gap
            would pair every later screen with the wrong row).
    """
    screens_dir = Path(screens_dir)
    try:
        names = os.listdir(screens_dir)
    except FileNotFoundError:
        raise AgcFormatError("screens folder is missing", screens_dir) from None
    except OSError as e:
        raise AgcFormatError(f"cannot list screens folder: {e.strerror}", screens_dir) from None
    ks = sorted(int(m.group(1)) for m in map(_SCREEN_RE.match, names) if m)
    for i, k in enumerate(ks):
        if k != i:
            raise AgcFormatError(
                f"screen missing (frame {i}) while screens up to {ks[-1]}.png exist", screens_dir / f"{i}.png"
            )
    return len(ks)


@dataclass
class Repairs:
    """What `repair_trajectory` changed in one trajectory (all counts of rows)."""

    rows_without_screen: int = 0
    screens_without_row: int = 0
    negative_rewards: int = 0
    absurd_scores: int = 0
    notes: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return bool(self.rows_without_screen or self.negative_rewards or self.absurd_scores)


def repair_trajectory(
    traj: Trajectory,
    n_screens: int,
    screens_dir: Path | None = None,
    *,
    strict: bool = False,
    absurd_score: int = ABSURD_SCORE,
) -> tuple[Trajectory, Repairs]:
    """Apply the documented repairs for the release's known quirks (docs/dataset.md).

    - More rows than screens (a collection bug): keep the first `n_screens` rows, as the dataset
      authors did. Extra screens without a row are ignored.
    - Negative rewards (80 Ms. Pac-Man files start with one; no AGC game can lose points): 0.
    - A running score >= `absurd_score`, or a reward that large: the row's reward is set to 0 (the
      score column is only recorded, never used).

    Args:
        n_screens: the number of screens (`count_screens`).
        screens_dir: the trajectory's screens folder, named in errors.
        strict: raise instead of repairing.

    Returns:
        The repaired trajectory (a copy if anything changed) and what was repaired.

    Raises:
        AgcFormatError: no screens at all, or any quirk when `strict`.
    """
    rep = Repairs()
    if n_screens == 0:
        raise AgcFormatError(f"trajectory has {len(traj)} rows but no screens", screens_dir or traj.path)
    if n_screens < len(traj):
        if strict:
            raise AgcFormatError(
                f"{len(traj)} rows but only {n_screens} screens (first row without a screen)",
                traj.path,
                int(traj.lineno[n_screens]),
            )
        rep.rows_without_screen = len(traj) - n_screens
        rep.notes.append(f"{rep.rows_without_screen} rows without a screen, truncated to {n_screens} rows")
        traj = traj.head(n_screens)
    rep.screens_without_row = max(0, n_screens - len(traj))

    reward = traj.reward
    absurd = (traj.score >= absurd_score) | (reward >= absurd_score)
    negative = (reward < 0) & ~absurd
    for mask, what in ((negative, "negative reward"), (absurd, "absurd score")):
        if mask.any():
            first = int(np.argmax(mask))
            if strict:
                raise AgcFormatError(
                    f"{what} (reward {int(reward[first])}, score {int(traj.score[first])})",
                    traj.path,
                    int(traj.lineno[first]),
                )
            rep.notes.append(
                f"{int(mask.sum())} row(s) with {what}, first at line {int(traj.lineno[first])}: "
                "reward set to 0"
            )
    rep.negative_rewards = int(negative.sum())
    rep.absurd_scores = int(absurd.sum())
    if rep.negative_rewards or rep.absurd_scores:
        reward = np.where(negative | absurd, 0, reward)
        traj = replace(traj, reward=reward)
    return traj, rep
