"""`agc-record`: record expert Ms. Pac-Man demonstrations in the AGC layout (v2 dialect).

    agc-record --game mspacman --episodes 10 --output DEMO_ROOT [--seed 0] [--frame-skip 4]

writes `DEMO_ROOT/trajectories/mspacman/<id>.txt` and `DEMO_ROOT/screens/mspacman/<id>/<k>.png`, which
`agc-to-lerobot DEMO_ROOT --game mspacman --fps 15 ...` reads unchanged (15 = 60 Hz / frame skip).

One row and one screen per decision: screen k is the observation the expert saw before pressing
action k (an ALE id: 2 UP, 3 RIGHT, 4 LEFT, 5 DOWN); row k's reward is what action k-1 earned and its
score the running total, as in AGC. After the last decision one more row holds the final screen with
its reward and terminal flag (1 at game over, 0 when `--max-steps` cut the episode) and action NOOP,
which the converter drops as outside the kept actions: so every decision is one training frame and
the rewards still add up to the game score.

Episodes play `AtariEnv` under the evaluation protocol (ALE v5: sticky actions 0.25 unless
`--sticky`), episode e with seed `--seed + e`. Ids are consecutive integers, after the largest id
already in DEMO_ROOT (so a second run appends), or from `--first-id`; an existing id is never
overwritten without `--overwrite`. The screens are written as the episode plays and the `.txt` last:
Ctrl-C (or SIGTERM) removes the unfinished episode's screens, finished episodes stay whole.
Per-episode summaries are printed as JSON and appended to `DEMO_ROOT/agc_record.jsonl`.
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from dataset_tools.agc_layout import (
    AGC_GAMES,
    ALE_ACTION_IDS,
    AgcRow,
    screens_dir,
    trajectory_path,
    write_screen,
    write_trajectory_text,
)
from dataset_tools.cli_signals import signals_raise_keyboard_interrupt

SUPPORTED_GAMES = ("mspacman",)
SUMMARY_FILE = "agc_record.jsonl"


class RecordingInterrupted(KeyboardInterrupt):
    """Ctrl-C during `record`: `finished` holds the summaries of the episodes kept on disk."""

    def __init__(self, finished: list[dict[str, Any]]) -> None:
        super().__init__(f"interrupted after {len(finished)} finished episode(s)")
        self.finished = finished


def existing_ids(root: Path, game: str) -> list[int]:
    """Ids of the finished trajectories (`<id>.txt`) already under `root`, ascending."""
    tdir = Path(root) / "trajectories" / game
    return sorted(int(p.stem) for p in tdir.glob("*.txt") if p.stem.isdigit()) if tdir.is_dir() else []


def plan_ids(root: Path, game: str, episodes: int, first_id: int | None, overwrite: bool) -> list[int]:
    """The ids to record: `first_id ...`, or after the largest existing id; refuses to overwrite.

    Raises:
        FileExistsError: a planned id already has a trajectory and `overwrite` is False.
    """
    have = existing_ids(root, game)
    start = first_id if first_id is not None else (have[-1] + 1 if have else 0)
    if start < 0:
        raise ValueError(f"--first-id must be >= 0, got {start}")
    ids = list(range(start, start + episodes))
    clash = sorted(set(ids) & set(have))
    if clash and not overwrite:
        raise FileExistsError(
            f"trajectories {clash} already exist under {root}; pass --overwrite to replace them, "
            "or leave out --first-id to append after the last id"
        )
    return ids


def _discard(root: Path, game: str, traj_id: int) -> None:
    """Remove a trajectory's file, temporary file and screens (an unfinished or replaced episode)."""
    tpath = trajectory_path(root, game, traj_id)
    tpath.unlink(missing_ok=True)
    tpath.with_suffix(".txt.partial").unlink(missing_ok=True)
    shutil.rmtree(screens_dir(root, game, traj_id), ignore_errors=True)


def record_episode(
    root: Path,
    game: str,
    traj_id: int,
    seed: int,
    env: Any,
    planner: Any,
    max_steps: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Play one expert episode and write it as trajectory `traj_id`; see the module docstring.

    Returns `{"traj_id", "seed", "score", "decisions", "rows", "terminated", "seconds"}`.
    """
    from lerobot_swinplus.expert.episodes import expert_actor, run_episode

    _discard(root, game, traj_id)  # stale screens of a crashed run, or an id being overwritten
    sdir = screens_dir(root, game, traj_id)
    sdir.mkdir(parents=True)
    rows: list[AgcRow] = []
    score, reward_in, terminal = 0, 0, False
    start = time.perf_counter()
    bar = tqdm(total=max_steps, desc=f"{game} #{traj_id} (seed {seed})", unit="dec", disable=not progress)
    try:
        for d in run_episode(env, expert_actor(planner), seed, max_steps):
            k = len(rows)
            write_screen(sdir / f"{k}.png", d.screen)
            # Row k: what the expert saw and pressed at decision k, with what decision k-1 earned.
            rows.append(AgcRow(frame=k, reward=reward_in, score=score, terminal=False, action=d.ale_action))
            reward_in = int(d.reward)
            score += reward_in
            terminal = d.terminated
            bar.update()
            bar.set_postfix(score=score, lives=d.lives, refresh=False)
        if not rows:
            raise ValueError(f"max_steps={max_steps}: an episode needs at least one decision")
        # The final state: its reward and terminal flag, and NOOP (dropped by the converter).
        k = len(rows)
        write_screen(sdir / f"{k}.png", env.render())
        rows.append(
            AgcRow(frame=k, reward=reward_in, score=score, terminal=terminal, action=ALE_ACTION_IDS["NOOP"])
        )
        write_trajectory_text(root, game, traj_id, rows)
    except BaseException:
        # KeyboardInterrupt above all: an episode is on disk whole or not at all.
        _discard(root, game, traj_id)
        raise
    finally:
        bar.close()
    return {
        "traj_id": traj_id,
        "seed": seed,
        "score": score,
        "decisions": len(rows) - 1,
        "rows": len(rows),
        "terminated": terminal,
        "seconds": round(time.perf_counter() - start, 2),
    }


def record(
    game: str,
    episodes: int,
    output: Path | str,
    seed: int = 0,
    frame_skip: int = 4,
    *,
    sticky: float = 0.25,
    depth: int | None = None,
    shallow_depth: int | None = None,
    danger_radius: int | None = None,
    max_steps: int | None = None,
    first_id: int | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Record `episodes` expert episodes under `output`; returns one summary dict per episode.

    Args:
        game: AGC game folder name; only `mspacman` has an expert.
        seed: episode e is played with `reset(seed=seed + e)`.
        frame_skip: emulator frames per decision (ALE v5: 4).
        sticky: ALE repeat_action_probability (v5: 0.25).
        depth, shallow_depth, danger_radius: planner knobs (see `LookaheadPlanner`; None = its default).
        max_steps: cut each episode after this many decisions (None: play to game over).
        first_id, overwrite: see `plan_ids`.

    Raises:
        RecordingInterrupted: on Ctrl-C / SIGTERM, after removing the unfinished episode.
    """
    if game not in SUPPORTED_GAMES:
        raise ValueError(f"no expert for game {game!r}; supported: {', '.join(SUPPORTED_GAMES)}")
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    from lerobot_swinplus.expert.episodes import make_env
    from lerobot_swinplus.expert.planner import LookaheadPlanner

    root = Path(output)
    ids = plan_ids(root, game, episodes, first_id, overwrite)
    env = make_env(
        task=f"{AGC_GAMES[game]}-v5",
        frameskip=frame_skip,
        repeat_action_probability=sticky,
        render_mode="rgb_array",
    )
    knobs = {"depth": depth, "shallow_depth": shallow_depth, "danger_radius": danger_radius}
    planner = LookaheadPlanner(frameskip=frame_skip, **{k: v for k, v in knobs.items() if v is not None})
    finished: list[dict[str, Any]] = []
    try:
        for e, traj_id in enumerate(ids):
            summary = record_episode(root, game, traj_id, seed + e, env, planner, max_steps, progress)
            finished.append(summary)
            with open(root / SUMMARY_FILE, "a") as f:
                f.write(json.dumps(summary) + "\n")
    except KeyboardInterrupt:
        raise RecordingInterrupted(finished) from None
    finally:
        env.close()
    return finished


def build_parser() -> argparse.ArgumentParser:
    from lerobot_swinplus.expert.planner import DEFAULT_DANGER_RADIUS, DEFAULT_DEPTH, DEFAULT_SHALLOW_DEPTH

    p = argparse.ArgumentParser(
        prog="agc-record",
        description="Record expert Ms. Pac-Man episodes in the AGC layout (v2). See docs/env_and_expert.md.",
    )
    p.add_argument("--game", default="mspacman", choices=SUPPORTED_GAMES, help="AGC game folder name")
    p.add_argument("--episodes", type=int, default=10, help="episodes to record (default 10)")
    p.add_argument("--output", required=True, type=Path, help="AGC root to write (created if missing)")
    p.add_argument("--seed", type=int, default=0, help="episode e uses seed SEED + e (default 0)")
    p.add_argument("--frame-skip", type=int, default=4, help="emulator frames per decision (default 4)")
    p.add_argument("--sticky", type=float, default=0.25, help="sticky-action probability (default 0.25)")
    p.add_argument(
        "--depth",
        type=int,
        default=DEFAULT_DEPTH,
        help=f"rollout decisions near a ghost (default {DEFAULT_DEPTH})",
    )
    p.add_argument(
        "--shallow-depth",
        type=int,
        default=DEFAULT_SHALLOW_DEPTH,
        help=f"rollout decisions when no ghost is near (default {DEFAULT_SHALLOW_DEPTH})",
    )
    p.add_argument(
        "--danger-radius",
        type=int,
        default=DEFAULT_DANGER_RADIUS,
        help=f"maze slots within which a ghost is near (default {DEFAULT_DANGER_RADIUS}); lower = faster",
    )
    p.add_argument(
        "--max-steps", type=int, default=None, help="cut episodes after N decisions (default: game over)"
    )
    p.add_argument(
        "--first-id", type=int, default=None, help="first trajectory id (default: after the largest)"
    )
    p.add_argument("--overwrite", action="store_true", help="replace trajectories whose ids already exist")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """The console script: one JSON line per finished episode, then a JSON summary line."""
    args = build_parser().parse_args(argv)
    # SIGTERM unwinds like Ctrl-C; SIGINT too even when the shell started us with it ignored
    # (background jobs of non-interactive shells), so `kill -INT` always drops the unfinished episode.
    try:
        with signals_raise_keyboard_interrupt(signal.SIGINT, signal.SIGTERM):
            episodes = record(
                args.game,
                args.episodes,
                args.output,
                seed=args.seed,
                frame_skip=args.frame_skip,
                sticky=args.sticky,
                depth=args.depth,
                shallow_depth=args.shallow_depth,
                danger_radius=args.danger_radius,
                max_steps=args.max_steps,
                first_id=args.first_id,
                overwrite=args.overwrite,
                progress=not args.no_progress,
            )
    except RecordingInterrupted as e:
        for s in e.finished:
            print(json.dumps(s))
        print(
            f"agc-record: interrupted; kept {len(e.finished)} finished episode(s) in {args.output}",
            file=sys.stderr,
        )
        return 130
    except (ValueError, FileExistsError) as e:
        print(f"agc-record: error: {e}", file=sys.stderr)
        return 2
    for s in episodes:
        print(json.dumps(s))
    scores = [s["score"] for s in episodes]
    print(json.dumps({"episodes": len(scores), "mean_score": sum(scores) / len(scores), "scores": scores}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
