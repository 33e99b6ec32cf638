"""`agc-record`: the console script of the demonstration recorder (`game/recorder.py`, whose docstring
says what is written and how).

    agc-record --game mspacman --episodes 10 --output DEMO_ROOT [--seed 0] [--noise 0.1] [--workers 2]
    agc-record --game spaceinvaders --episodes 10 --output DEMO_ROOT --policy CKPT --beta 0.3   # DAgger

Prints one JSON line per finished episode, then a JSON summary line.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dataset_tools.agc_errors import AgcError
from dataset_tools.cli_signals import signals_raise_keyboard_interrupt

from .atari_env import DEFAULT_MAX_POOL_FRAMES
from .record_plan import DEFAULT_NOOP_MAX
from .recorder import SUPPORTED_GAMES, RecordingInterrupted, record


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="agc-record",
        description="Record expert-labelled episodes in the AGC layout (v2). See docs/env_and_expert.md "
        "and docs/games.md.",
    )
    p.add_argument(
        "--game",
        default="mspacman",
        help=f"AGC game folder name, one with an expert: {', '.join(SUPPORTED_GAMES)} (default mspacman)",
    )
    p.add_argument("--episodes", type=int, default=10, help="episodes to record (default 10)")
    p.add_argument("--output", required=True, type=Path, help="AGC root to write (created if missing)")
    p.add_argument("--seed", type=int, default=0, help="episode e uses seed SEED + e (default 0)")
    p.add_argument("--frame-skip", type=int, default=4, help="emulator frames per decision (default 4)")
    p.add_argument("--sticky", type=float, default=0.25, help="sticky-action probability (default 0.25)")
    p.add_argument(
        "--max-pool-frames",
        type=int,
        default=DEFAULT_MAX_POOL_FRAMES,
        help="each screen is the pixel-wise max of the decision's last N emulator frames "
        f"(default {DEFAULT_MAX_POOL_FRAMES}, as the atari env's observation; 1: the last frame)",
    )
    p.add_argument(
        "--noop-max",
        type=int,
        default=DEFAULT_NOOP_MAX,
        help=f"longest no-op start in emulator frames, drawn per seed (default {DEFAULT_NOOP_MAX})",
    )
    p.add_argument(
        "--noop-phases",
        default="0,1,2,3",
        help="allowed no-op start lengths mod 4, comma-separated (default all; see the docs)",
    )
    p.add_argument(
        "--noise", type=float, default=0.0, help="probability of a random press instead (default 0)"
    )
    p.add_argument(
        "--policy", type=Path, help="DAgger: a pretrained_model folder that acts with prob 1 - BETA"
    )
    p.add_argument(
        "--beta",
        type=float,
        default=None,
        help="DAgger: probability that the expert acts (default 0 with --policy)",
    )
    p.add_argument(
        "--max-steps", type=int, default=None, help="cut episodes after N decisions (default: game over)"
    )
    p.add_argument(
        "--first-id", type=int, default=None, help="first trajectory id (default: after the largest)"
    )
    p.add_argument("--overwrite", action="store_true", help="replace trajectories whose ids already exist")
    p.add_argument("--workers", type=int, default=1, help="episodes played at a time (processes)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """The console script: one JSON line per finished episode, then a JSON summary line."""
    args = build_parser().parse_args(argv)
    if args.beta is not None and args.policy is None:
        print("agc-record: error: --beta needs --policy CKPT", file=sys.stderr)
        return 2
    beta = 0.0 if args.beta is None and args.policy is not None else (1.0 if args.beta is None else args.beta)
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
                max_pool_frames=args.max_pool_frames,
                max_steps=args.max_steps,
                noop_max=args.noop_max,
                noop_phases=_phases(args.noop_phases),
                noise=args.noise,
                policy=args.policy,
                beta=beta,
                first_id=args.first_id,
                overwrite=args.overwrite,
                progress=not args.no_progress,
                workers=args.workers,
            )
    except RecordingInterrupted as e:
        for s in e.finished:
            print(json.dumps(s))
        print(
            f"agc-record: interrupted; kept {len(e.finished)} finished episode(s) in {args.output}",
            file=sys.stderr,
        )
        return 130
    except (ValueError, FileExistsError, AgcError) as e:
        print(f"agc-record: error: {e}", file=sys.stderr)
        return 2
    for s in episodes:
        print(json.dumps(s))
    print(json.dumps(overall_summary(episodes)))
    return 0


def _phases(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(p) for p in text.split(",") if p.strip())
    except ValueError:
        raise ValueError(f"--noop-phases must be integers 0..3, comma-separated, got {text!r}") from None


def overall_summary(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """The last line of the CLI's output: scores, frames and who acted, over all episodes."""
    scores = [s["score"] for s in episodes]
    actors: Counter[str] = Counter()
    for s in episodes:
        actors.update(s["actors"])
    decisions = sum(s["decisions"] for s in episodes)
    frozen = sum(s["frozen"] for s in episodes)
    frames = sum(s["training_frames"] for s in episodes)
    labelled = sum(s["policy_labelled"] for s in episodes)
    return {
        "episodes": len(scores),
        "mean_score": sum(scores) / len(scores),
        "scores": scores,
        "decisions": decisions,
        "frozen": frozen,
        "training_frames": frames,
        "actors": dict(sorted(actors.items())),
        "policy_labelled": labelled,
        "policy_agreement": sum(s["policy_agreed"] for s in episodes) / labelled if labelled else None,
    }


if __name__ == "__main__":
    sys.exit(main())
