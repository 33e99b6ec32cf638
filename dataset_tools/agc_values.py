"""The expert's press values beside a recorded trajectory: `<root>/values/<game>/<N>.csv`.

    frame,UP,RIGHT,LEFT,DOWN
    61,-3.4,-3.4,-10003.2,6.6

One row per decision the expert valued (frozen boards have none), in frame order: the rollout value
of every class of the game's action set (`agc_games.default_actions`), in class order, before any
tie-break, so equal values are exact ties. A press the game would ignore (into a wall) carries the
value of what the game does instead. Only `agc-record` writes the file; the AGC trajectory and its
screens are unchanged, so other readers of the layout never see it, and a release has none.

`agc-to-lerobot` carries the values into the dataset as the feature `expert.press_values` when every
converted trajectory has this file (docs/dataset.md).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dataset_tools.agc_errors import AgcFormatError

# The dataset feature the converter writes the values to.
VALUES_FEATURE = "expert.press_values"


def values_path(root: Path, game: str, traj_id: int) -> Path:
    return Path(root) / "values" / game / f"{traj_id}.csv"


def write_values(
    root: Path, game: str, traj_id: int, names: Sequence[str], rows: Sequence[tuple[int, np.ndarray]]
) -> None:
    """Write `(frame, values)` per valued decision, `values` `(len(names),)`, atomically (a `.partial`
    file, then a rename)."""
    path = values_path(root, game, traj_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".csv.partial")
    with open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["frame", *names])
        for frame, values in rows:
            if len(values) != len(names):
                raise ValueError(f"frame {frame}: {len(values)} values for {len(names)} classes")
            writer.writerow([frame, *(f"{float(v):.4f}" for v in values)])
    os.replace(tmp, path)


def discard_values(root: Path, game: str, traj_id: int) -> None:
    path = values_path(root, game, traj_id)
    path.unlink(missing_ok=True)
    path.with_suffix(".csv.partial").unlink(missing_ok=True)


def read_values(
    root: Path, game: str, traj_id: int, n_rows: int
) -> tuple[tuple[str, ...], np.ndarray] | None:
    """`(names, values)`: the classes in the header and `(n_rows, len(names))` float32 values per
    trajectory row, NaN where the file has no row; None without a file.

    Raises:
        AgcFormatError: a bad header or row (naming the file and line): a missing or extra field, a
            value that is not a finite number, a frame out of order or outside the trajectory.
    """
    path = values_path(root, game, traj_id)
    if not path.is_file():
        return None
    with open(path, newline="") as f:
        lines = list(csv.reader(f))
    if not lines or lines[0][:1] != ["frame"] or len(lines[0]) < 2:
        raise AgcFormatError("expected a header 'frame,<class>,...'", path, 1)
    names = tuple(lines[0][1:])
    values = np.full((n_rows, len(names)), np.nan, dtype=np.float32)
    last = -1
    for ln, row in enumerate(lines[1:], start=2):
        if len(row) != len(names) + 1:
            raise AgcFormatError(f"{len(row)} fields, the header has {len(names) + 1}", path, ln)
        try:
            frame, numbers = int(row[0]), [float(v) for v in row[1:]]
        except ValueError:
            raise AgcFormatError(f"row {','.join(row)!r} is not a frame and numbers", path, ln) from None
        if not all(math.isfinite(v) for v in numbers):
            raise AgcFormatError(f"frame {frame}: values must be finite, got {row[1:]}", path, ln)
        if not last < frame < n_rows:
            raise AgcFormatError(
                f"frame {frame} after frame {last} (frames ascend, within the trajectory's {n_rows} rows)",
                path,
                ln,
            )
        values[frame], last = numbers, frame
    return names, values


def class_values(found: tuple[tuple[str, ...], np.ndarray], classes: Sequence[str]) -> np.ndarray | None:
    """`found`'s values (`read_values`) as `(n_rows, len(classes))`, columns in `classes` order; None
    when the file lacks one of the classes (a dataset converted with another `--actions`)."""
    names, values = found
    if not set(classes) <= set(names):
        return None
    return values[:, [names.index(c) for c in classes]]
