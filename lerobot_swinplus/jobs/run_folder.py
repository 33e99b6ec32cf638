"""The main job's run folder: where each stage writes, and `job.json`, the record of the stages that
completed (their results, timings, training curves and the flags of the run), which `--resume` reads.

A stage counts as completed once its result is in `job.json`; the file is replaced atomically after
each stage, so an interrupted job leaves it at the last whole stage.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .commands import screen_pool

STATE_FILE = "job.json"
# Flags that do not change what the stages compute.
NOT_COMPARED = ("output", "overwrite", "resume")
# One writer of job.json at a time (`Job.complete` from threads, `Job.save`).
_SAVING = threading.RLock()


def write_json_atomic(path: Path, obj: Any) -> None:
    """`obj` as JSON at `path`, replaced in one step: a reader finds the old file or the new one."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    os.replace(tmp, path)


def flag_values(args: argparse.Namespace, not_compared: tuple[str, ...] = NOT_COMPARED) -> dict[str, Any]:
    """The run's flags as JSON values (paths as strings), without those in `not_compared`."""
    return {
        k: (str(v) if isinstance(v, Path) else list(v) if isinstance(v, tuple) else v)
        for k, v in sorted(vars(args).items())
        if k not in not_compared
    }


def changed_flags(before: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """`--flag (was X, now Y)` for every flag whose value differs between two runs."""
    out = []
    for k in sorted(set(before) | set(now)):
        if before.get(k) != now.get(k):
            name = "--policy.* flags" if k == "policy_args" else "--" + k.replace("_", "-")
            out.append(f"{name} (was {before.get(k)!r}, now {now.get(k)!r})")
    return out


@dataclass
class Job:
    """The run folder, what the stages leave there, and which stages completed."""

    out: Path
    recipe: Any  # recipes.Recipe
    args: argparse.Namespace
    timings: dict[str, float] = field(default_factory=dict)
    rounds: list[dict] = field(default_factory=list)
    curves: list[dict] = field(default_factory=list)
    done: dict[str, Any] = field(default_factory=dict)
    elapsed_before: float = 0.0  # seconds the interrupted runs of this job already took
    started: float = field(default_factory=time.perf_counter)

    # ---- where the stages write ---------------------------------------------------------------
    @property
    def logs(self) -> Path:
        return self.out / "logs"

    @property
    def demos(self) -> Path:
        return Path(self.args.agc_root) if self.args.agc_root else self.out / "demos"

    @property
    def max_pool_frames(self) -> int:
        """The screen pooling of every recording and game of the job: the recipe's, or 1 for an AGC
        release (`commands.screen_pool`)."""
        return screen_pool(self.args.agc_root, self.recipe.max_pool_frames)

    @property
    def game(self) -> str:
        """The AGC game the job trains and plays (`--game`)."""
        return self.args.game

    @property
    def heldout_demos(self) -> Path:
        return self.out / "heldout"

    @property
    def heldout_dataset(self) -> Path:
        return self.out / "heldout_dataset"

    def dataset(self, r: int) -> Path:
        return self.out / "data" / f"round{r}"

    def train_dir(self, r: int, candidate: int | None = None) -> Path:
        return self.out / "train" / (f"round{r}" if candidate is None else f"round{r}_c{candidate}")

    def episode_logs(self, agent: str) -> Path:
        return self.out / "episodes" / agent

    # ---- bookkeeping --------------------------------------------------------------------------
    def timed(self, name: str, t0: float) -> None:
        self.timings[f"{name}_s"] = self.timings.get(f"{name}_s", 0.0) + time.perf_counter() - t0

    def total_s(self) -> float:
        return self.elapsed_before + time.perf_counter() - self.started

    def round(self, r: int) -> dict:
        return next(x for x in self.rounds if x["round"] == r)

    def set_round(self, info: dict) -> None:
        """Round `info["round"]`'s row, replacing a row of an interrupted attempt."""
        self.rounds = sorted(
            [x for x in self.rounds if x["round"] != info["round"]] + [info], key=lambda x: x["round"]
        )

    def result(self, key: str) -> Any | None:
        """What stage `key` returned, if it completed (in this run or an interrupted one)."""
        return self.done.get(key)

    def complete(self, key: str, result: Any) -> Any:
        """Mark stage `key` completed with `result` and write `job.json`; returns `result`. Stages
        running side by side in threads (round 0's candidates) complete one at a time."""
        with _SAVING:
            self.done[key] = result
            self.save()
        return result

    @staticmethod
    def clear(*paths: Path) -> None:
        """Remove what an unfinished attempt of a stage left (the stage starts over)."""
        for p in paths:
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()

    # ---- job.json -----------------------------------------------------------------------------
    def save(self) -> None:
        with _SAVING:
            self._write()

    def _write(self) -> None:
        state = {
            "flags": flag_values(self.args),
            "done": self.done,
            "timings": self.timings,
            "rounds": self.rounds,
            "curves": self.curves,
            "elapsed_s": self.total_s(),
        }
        write_json_atomic(self.out / STATE_FILE, state)

    def load(self) -> dict[str, Any]:
        """Restore the completed stages from `job.json`; returns the flags that run was given."""
        state = json.loads((self.out / STATE_FILE).read_text())
        self.done, self.timings = state["done"], state["timings"]
        self.rounds, self.curves = state["rounds"], state["curves"]
        self.elapsed_before = state["elapsed_s"]
        return state["flags"]
