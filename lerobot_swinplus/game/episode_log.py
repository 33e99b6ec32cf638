"""What an agent did in an episode, written by the env itself: the classes it pressed, the rewards, and
screens at fixed intervals. `--env.episode_log_dir=DIR` turns it on for lerobot-eval (and for the
project's own agents through `AtariEnv(episode_log_dir=...)`), so the report can show the evaluated
episodes (filmstrips, action distributions) without playing them again.

One file per seeded episode, `DIR/seed_<seed>.npz`:
    actions         (T,) int8     class index pressed at each decision
    rewards         (T,) float32  reward of each decision
    lives           (T,) int8     lives left after each decision (ALE's `lives`)
    ram             (T, 128) uint8 the console RAM after each decision: for analysing what happened
                                  (`life_ends`), never an input of the policy
    snapshot_steps  (N,) int32    decision index of each snapshot (0 = the screen after reset)
    snapshots       (N, 210, 160, 3) uint8
    finished        ()  bool      the game ended (False: cut by a time limit or the env closed)
Episodes started without a seed (a vector env's auto-reset after the counted one) are not logged.
Logs written before `lives` and `ram` existed read without them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class EpisodeLog:
    """The running log of one seeded episode; `save` writes it atomically."""

    seed: int
    snapshot_every: int
    actions: list[int] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    lives: list[int] = field(default_factory=list)
    ram: list[np.ndarray] = field(default_factory=list)
    snapshot_steps: list[int] = field(default_factory=list)
    snapshots: list[np.ndarray] = field(default_factory=list)
    last_screen: np.ndarray | None = None

    def start(self, screen: np.ndarray) -> None:
        self._snap(0, screen)

    def add(self, action: int, reward: float, screen: np.ndarray, lives: int, ram: np.ndarray) -> None:
        self.actions.append(action)
        self.rewards.append(reward)
        self.lives.append(lives)
        self.ram.append(np.array(ram, np.uint8, copy=True))
        self.last_screen = screen
        if len(self.actions) % self.snapshot_every == 0:
            self._snap(len(self.actions), screen)

    def save(self, directory: Path, finished: bool) -> Path:
        """Write `directory/seed_<seed>.npz` (through a temporary file, so a reader never sees half)."""
        if self.last_screen is not None and self.snapshot_steps[-1] != len(self.actions):
            self._snap(len(self.actions), self.last_screen)  # the last screen (game over) ends a filmstrip
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / f"seed_{self.seed}.npz"
        tmp = directory / f".seed_{self.seed}.{os.getpid()}.tmp.npz"
        np.savez_compressed(
            tmp,
            actions=np.asarray(self.actions, np.int8),
            rewards=np.asarray(self.rewards, np.float32),
            lives=np.asarray(self.lives, np.int8),
            ram=np.stack(self.ram).astype(np.uint8) if self.ram else np.zeros((0, 128), np.uint8),
            snapshot_steps=np.asarray(self.snapshot_steps, np.int32),
            snapshots=np.stack(self.snapshots).astype(np.uint8),
            finished=np.asarray(finished),
        )
        os.replace(tmp, path)
        return path

    def _snap(self, step: int, screen: np.ndarray) -> None:
        self.snapshot_steps.append(step)
        self.snapshots.append(np.array(screen, np.uint8, copy=True))


def read_episode_logs(directory: Path) -> dict[int, dict[str, np.ndarray]]:
    """Every `seed_<seed>.npz` of `directory`, by seed (the arrays of the module docstring plus
    `score`, the sum of rewards, and `running_score` at each snapshot)."""
    logs = {}
    for path in sorted(Path(directory).glob("seed_*.npz")):
        with np.load(path) as f:
            log = {k: f[k] for k in f.files}
        cumulative = np.concatenate([[0.0], np.cumsum(log["rewards"], dtype=np.float64)])
        log["score"] = float(cumulative[-1])
        log["running_score"] = cumulative[log["snapshot_steps"]]
        logs[int(path.stem.removeprefix("seed_"))] = log
    return logs
