"""The conversion summary: what was read, kept, dropped (per reason), repaired, and the score statistics.

Its invariant (tested): `frames.kept + sum(frames.dropped.values()) == frames.read`, and
`trajectories.converted + sum(trajectories.skipped.values()) == trajectories.read`. `presses` gives,
for each of the 18 ALE presses, its label in this conversion (`kept` as itself, `mapped` to another
class, or `dropped`, `agc_actions`) and how many stride candidates had it (frozen boards left out:
their row's action is no press, `frames.dropped.frozen_board` counts them).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from dataset_tools.agc_actions import ActionSet
from dataset_tools.agc_episode import EpisodePlan
from dataset_tools.agc_layout import ALE_ACTION_NAMES
from dataset_tools.agc_parser import Repairs, Trajectory

SUMMARY_FILE = "agc_summary.json"  # in the dataset's meta/


@dataclass
class SummaryBuilder:
    """Accumulates the summary while trajectories are read and episodes written."""

    actions: ActionSet
    found: int = 0
    read: int = 0
    dialects: dict[str, int] = field(default_factory=lambda: {"v1": 0, "v2": 0})
    skipped: dict[str, int] = field(default_factory=lambda: {"min_score": 0, "no_kept_frames": 0})
    frames_read: int = 0
    dropped: dict[str, int] = field(
        default_factory=lambda: {
            "rows_without_screen": 0,
            "min_score": 0,
            "stride": 0,
            "frozen_board": 0,
            "action_outside_set": 0,
        }
    )
    repairs: dict[str, dict[str, int]] = field(
        default_factory=lambda: {
            k: {"trajectories": 0, "rows": 0}
            for k in ("rows_without_screen", "negative_reward", "absurd_score", "screens_without_row")
        }
    )
    warnings: list[str] = field(default_factory=list)
    dropped_actions: np.ndarray = field(
        default_factory=lambda: np.zeros(len(ALE_ACTION_NAMES), dtype=np.int64)
    )
    presses: np.ndarray = field(default_factory=lambda: np.zeros(len(ALE_ACTION_NAMES), dtype=np.int64))
    kept_actions: np.ndarray | None = None
    mapped: int = 0
    screens_resized: int = 0
    screens_reencoded: int = 0
    converted: list[EpisodePlan] = field(default_factory=list)

    def add_read(self, raw: Trajectory, repairs: Repairs) -> None:
        """Count a parsed trajectory (`raw`: before repair) and what its repair changed."""
        self.read += 1
        self.dialects[raw.dialect] += 1
        self.frames_read += len(raw)
        self.dropped["rows_without_screen"] += repairs.rows_without_screen
        for key, rows in (
            ("rows_without_screen", repairs.rows_without_screen),
            ("negative_reward", repairs.negative_rewards),
            ("absurd_score", repairs.absurd_scores),
            ("screens_without_row", repairs.screens_without_row),
        ):
            if rows:
                self.repairs[key]["trajectories"] += 1
                self.repairs[key]["rows"] += rows
        self.warnings.extend(f"{raw.path}: {note}" for note in repairs.notes)

    def add_skipped(self, plan: EpisodePlan, reason: str) -> None:
        """A trajectory that was read but is not converted (`reason` in `skipped`)."""
        self.skipped[reason] += 1
        if reason == "min_score":  # the whole trajectory goes; its rows count under this reason
            self.dropped["min_score"] += plan.n_rows
        else:
            self._count_drops(plan)

    def add_converted(self, plan: EpisodePlan) -> None:
        self.converted.append(plan)
        self._count_drops(plan)
        self.mapped += plan.mapped
        hist = np.bincount(plan.action, minlength=len(self.actions))
        self.kept_actions = hist if self.kept_actions is None else self.kept_actions + hist

    def _count_drops(self, plan: EpisodePlan) -> None:
        self.dropped["stride"] += plan.dropped_stride
        self.dropped["frozen_board"] += plan.dropped_frozen
        self.dropped["action_outside_set"] += int(plan.dropped_actions.sum())
        self.dropped_actions += plan.dropped_actions
        self.presses += plan.presses

    def to_dict(self, **context: object) -> dict:
        """The summary as JSON-ready data; `context` (game, paths, settings, timing) goes first."""
        scores = np.array([p.score for p in self.converted], dtype=np.float64)
        kept = int(sum(len(p) for p in self.converted))
        kept_hist = self.kept_actions if self.kept_actions is not None else np.zeros(len(self.actions), int)
        return {
            **context,
            "actions": list(self.actions.names),
            "dialects": dict(self.dialects),
            "trajectories": {
                "found": self.found,
                "read": self.read,
                "converted": len(self.converted),
                "skipped": dict(self.skipped),
                "ids": [p.traj_id for p in self.converted],
            },
            "frames": {"read": self.frames_read, "kept": kept, "dropped": dict(self.dropped)},
            "action_histogram": {n: int(c) for n, c in zip(self.actions.names, kept_hist, strict=True)},
            "mapped": self.mapped,
            "dropped_actions": {ALE_ACTION_NAMES[i]: int(c) for i, c in enumerate(self.dropped_actions) if c},
            "presses": {
                name: {"rule": self.actions.rules[i], "label": self.actions.label(i), "frames": int(n)}
                for i, (name, n) in enumerate(zip(ALE_ACTION_NAMES, self.presses, strict=True))
            },
            "repairs": {
                **{k: dict(v) for k, v in self.repairs.items()},
                "screens_resized": self.screens_resized,
                "screens_reencoded": self.screens_reencoded,
            },
            "scores": score_stats(scores),
            "warnings": list(self.warnings),
        }


def score_stats(scores: Sequence[float] | np.ndarray) -> dict[str, float | int | None]:
    """Count, mean, std, min, median, max of episode scores (None when there are none)."""
    s = np.asarray(scores, dtype=np.float64)
    if s.size == 0:
        return {"episodes": 0, "mean": None, "std": None, "min": None, "median": None, "max": None}
    return {
        "episodes": int(s.size),
        "mean": float(s.mean()),
        "std": float(s.std()),
        "min": float(s.min()),
        "median": float(np.median(s)),
        "max": float(s.max()),
    }
