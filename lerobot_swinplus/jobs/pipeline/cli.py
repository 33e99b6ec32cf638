"""The main job: expert demonstrations -> LeRobot dataset -> lerobot-train -> DAgger rounds ->
lerobot-eval -> report.

    swinplus-pipeline --output runs/main                  # default recipe, ~17 min on 2 CPU cores
    swinplus-pipeline --output runs/long --scale long     # the longer budget, ~1.5 h (<= 2 h)
    swinplus-pipeline --output runs/paper --scale paper   # Table 3: one frame, 9,216 frames, 100 epochs
    swinplus-pipeline --output runs/si --game spaceinvaders   # another game (docs/games.md)
    swinplus-pipeline --output runs/agc --agc-root AGC    # the real AGC release instead of recording
    swinplus-pipeline --output runs/main --resume         # continue an interrupted run

Stages, each a real console script with its log in `<output>/logs/`, each announced on the console
when it starts and ends, with a live progress line read from its log meanwhile:

1. record: `agc-record` plays the expert (with exploration noise) for the training episodes, and one
   more episode, apart, for the held-out accuracy;
2. convert: `agc-to-lerobot`, frozen-board decisions dropped;
3. train: `lerobot-train --policy.type=swinplus` (behaviour cloning, round 0); with `--candidates N`,
   N runs side by side (training seeds `--train-seed` + k), each played on selection games through
   `lerobot-eval` (seeds 3000..), and the job goes on with the one that scores most;
4. DAgger rounds (`--dagger-rounds N`): `agc-record --policy <latest checkpoint> --beta B` appends
   episodes the policy plays, labelled by the expert; the whole root is converted again and training
   continues from the latest checkpoint (`lerobot-train --policy.path`);
5. held-out accuracy of every head on the held-out episode (`python -m lerobot_swinplus.jobs.validation`);
6. play: `lerobot-eval --env.type=atari` on seeds 1000.. and, on the other core meanwhile, the random
   agent and the expert on the same seeds, unless the baseline cache holds their games (`baseline_cache`:
   then lerobot-eval gets every core); every env logs the episodes it plays (`--env.episode_log_dir`);
7. report: `<output>/report.md` (+ `report.json`, `curves.png`, `scores.png`, filmstrips of the best
   and worst episode, `actions.png`, links to lerobot-eval's videos).

`<output>/job.json` records each completed stage; after Ctrl-C or SIGTERM, `--resume` with the same
flags continues after the last completed one.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import signal
import sys
from dataclasses import replace
from pathlib import Path

from dataset_tools.cli_signals import signals_raise_keyboard_interrupt

from ...game.atari_env import DEFAULT_FRAMESKIP
from ..commands import agc_release_problem, resume_command, stop_all
from ..console import Stage, shown
from ..games import GAMES, for_game, game_problem
from ..recipes import SCALES, Recipe, merge_policy_args
from ..run_folder import STATE_FILE, Job, changed_flags, flag_values
from .evaluate_stages import evaluate_stage, watch_stage
from .record_stages import onpolicy_stage
from .report_stage import report_stage, score_table
from .train_stages import behaviour_cloning_stage, dagger_round_stage, heldout_stage


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swinplus-pipeline", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--output", type=Path, default=Path("runs/main"), help="run folder (refused if not empty)")
    p.add_argument("--scale", choices=sorted(SCALES), default="default", help="the recipe (default: default)")
    p.add_argument(
        "--game",
        default="mspacman",
        help="the AGC game: mspacman (default), spaceinvaders, qbert, pinball (recorded by their experts) or "
        "revenge (from --agc-root only); docs/games.md",
    )
    p.add_argument(
        "--agc-root", type=Path, help="convert this AGC release instead of recording demonstrations"
    )
    p.add_argument("--episodes", type=int, help="expert episodes to record (overrides the scale)")
    p.add_argument("--epochs", type=float, help="round-0 training epochs (overrides the scale's steps)")
    p.add_argument("--steps", type=int, help="round-0 training steps (overrides epochs)")
    p.add_argument(
        "--train-processes",
        type=int,
        help="lerobot-train processes, data-parallel through accelerate (overrides the scale)",
    )
    p.add_argument(
        "--candidates",
        type=int,
        help="round-0 training runs side by side (training seeds --train-seed + k); the job keeps the "
        "one that scores most on --select-episodes selection games (default: the scale's)",
    )
    p.add_argument(
        "--select-episodes", type=int, help="selection games per candidate (default: the scale's, 30)"
    )
    p.add_argument("--dagger-rounds", type=int, help="DAgger rounds after round 0 (overrides the scale)")
    p.add_argument("--dagger-episodes", type=int, help="episodes recorded per DAgger round")
    p.add_argument("--dagger-steps", type=int, help="training steps per DAgger round (overrides the scale)")
    p.add_argument("--eval-episodes", type=int, default=30)
    p.add_argument(
        "--onpolicy-episodes",
        type=int,
        help="episodes the checkpoint plays while the expert labels its states, for the on-policy "
        "agreement (0: skip; default: the scale's)",
    )
    p.add_argument("--eval-batch-size", type=int, default=30, help="lerobot-eval's --eval.batch_size")
    p.add_argument("--expert-episodes", type=int, help="expert baseline episodes (default: all eval seeds)")
    p.add_argument(
        "--max-episode-steps", type=int, help="cap on env steps per eval episode (default: full game)"
    )
    p.add_argument("--seed", type=int, default=1000, help="first evaluation seed (lerobot-eval's --seed)")
    p.add_argument("--record-seed", type=int, default=0)
    p.add_argument("--train-seed", type=int, default=1000)
    p.add_argument("--noise", type=float, help="exploration noise while recording (overrides the scale)")
    p.add_argument(
        "--max-pool-frames",
        type=int,
        help="each screen the pixel-wise max of a decision's last N emulator frames, in the recording and "
        f"in every game (1..{DEFAULT_FRAMESKIP}; overrides the scale's; an AGC release's screens are single "
        "frames, so --agc-root takes only 1)",
    )
    p.add_argument("--overwrite", action="store_true", help="replace a non-empty --output")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run in --output after its last completed stage (same flags)",
    )
    p.epilog = (
        "Any --policy.FIELD=VALUE is passed to lerobot-train for round 0, after the recipe's own policy "
        "flags (e.g. --policy.n_obs_steps=1 --policy.token_norm=layer --policy.scheduler=constant "
        "--policy.dropout=0.5 for the paper's configuration)."
    )
    return p


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The job's flags; `--policy.*` flags are collected for lerobot-train, anything else is refused."""
    args, rest = build_parser().parse_known_args(argv)
    bad = [a for a in rest if not a.startswith("--policy.") or "=" not in a]
    if bad:
        build_parser().error(f"unrecognized arguments: {' '.join(bad)}")
    args.policy_args = tuple(rest)
    if args.game in GAMES:
        args.max_episode_steps = GAMES[args.game].eval_steps(args.max_episode_steps)
    return args


def recipe_from(args: argparse.Namespace) -> Recipe:
    recipe = for_game(SCALES[args.scale], args.scale, GAMES[args.game])
    overrides = {
        "episodes": args.episodes,
        "epochs": args.epochs,
        "steps": args.steps,
        "train_processes": args.train_processes,
        "candidates": args.candidates,
        "select_episodes": args.select_episodes,
        "dagger_rounds": args.dagger_rounds,
        "dagger_episodes": args.dagger_episodes,
        "dagger_steps": args.dagger_steps,
        "noise": args.noise,
        "max_pool_frames": args.max_pool_frames,
        "onpolicy_episodes": args.onpolicy_episodes,
    }
    recipe = replace(recipe, **{k: v for k, v in overrides.items() if v is not None})
    if args.epochs is not None and args.steps is None:
        recipe = replace(recipe, steps=None)  # an explicit --epochs beats the scale's fixed steps
    return replace(recipe, policy_args=merge_policy_args(recipe.policy_args, args.policy_args))


# The smallest value each numeric flag takes (None: the flag was not given).
_AT_LEAST = {
    "episodes": 1,
    "steps": 1,
    "train_processes": 1,
    "candidates": 1,
    "select_episodes": 1,
    "dagger_rounds": 0,
    "dagger_episodes": 1,
    "dagger_steps": 1,
    "eval_episodes": 1,
    "eval_batch_size": 1,
    "expert_episodes": 1,
    "max_episode_steps": 1,
    "onpolicy_episodes": 0,
}


def _fail(message: str) -> SystemExit:
    return SystemExit(f"swinplus-pipeline: error: {message}")


def check_args(args: argparse.Namespace) -> None:
    """Refuse impossible flags before any work, with one line naming the flag and its value."""
    for name, low in _AT_LEAST.items():
        value = getattr(args, name)
        if value is not None and value < low:
            raise _fail(f"--{name.replace('_', '-')} must be >= {low}, got {value}")
    if args.epochs is not None and not args.epochs > 0:
        raise _fail(f"--epochs must be > 0, got {args.epochs}")
    if args.noise is not None and not 0.0 <= args.noise <= 1.0:
        raise _fail(f"--noise must be in [0, 1], got {args.noise}")
    pool = args.max_pool_frames
    if pool is not None and not 1 <= pool <= DEFAULT_FRAMESKIP:
        raise _fail(f"--max-pool-frames must be in [1, frameskip={DEFAULT_FRAMESKIP}], got {pool}")
    if args.resume and args.overwrite:
        raise _fail("--resume and --overwrite exclude each other")
    if problem := game_problem(args.game, bool(args.agc_root)):
        raise _fail(problem)
    if args.agc_root:
        if args.dagger_rounds:
            raise _fail("--dagger-rounds needs recorded demonstrations, not --agc-root")
        if pool not in (None, 1):
            raise _fail(
                f"--max-pool-frames {pool}: an AGC release's screens are single frames (--agc-root takes 1)"
            )
        if problem := agc_release_problem(args.agc_root, args.game):
            raise _fail(problem)
    out = args.output.resolve()
    if out.exists() and not out.is_dir():
        raise _fail(f"--output {args.output} is a file, not a folder")
    parent = next(p for p in (out, *out.parents) if p.exists())
    if not parent.is_dir():
        raise _fail(f"--output {args.output} cannot be written ({parent} is a file)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise _fail(f"--output {args.output} cannot be written ({parent} is not writable)")


def prepare(args: argparse.Namespace) -> Job:
    """The validated recipe and an empty run folder (or, with `--resume`, the interrupted run's
    completed stages), or SystemExit with the reason; nothing is written before the checks pass."""
    check_args(args)
    try:
        recipe = recipe_from(args)
    except ValueError as e:
        raise _fail(str(e)) from None
    if args.agc_root:
        recipe = replace(recipe, dagger_rounds=0)
    out: Path = args.output.resolve()
    job = Job(out, recipe, args)
    if args.resume:
        if not (out / STATE_FILE).is_file():
            raise _fail(
                f"--resume: {shown(out)} holds no {STATE_FILE}, nothing to resume (run without --resume)"
            )
        differ = changed_flags(job.load(), flag_values(args))
        if differ:
            raise _fail("--resume: flags differ from the interrupted run's: " + "; ".join(differ))
        print(f"resuming {shown(out)}: completed stages {', '.join(job.done) or 'none'}")
        return job
    if out.exists() and any(out.iterdir()):
        if not args.overwrite:
            raise _fail(
                f"{shown(out)} is not empty (pass --overwrite to replace it, or --resume to continue it)"
            )
        shutil.rmtree(out)
    job.logs.mkdir(parents=True)
    job.save()
    return job


def run_job(job: Job, command: str) -> Path:
    """Every stage in order (each skipped if `job.json` says it completed); returns the report."""
    ckpt, expert, split = behaviour_cloning_stage(job)
    for r in range(1, job.recipe.dagger_rounds + 1):
        ckpt = dagger_round_stage(job, r, ckpt)
    heldout = heldout_stage(job, ckpt, split)
    scores = evaluate_stage(job, ckpt)
    onpolicy = onpolicy_stage(job, ckpt)
    with Stage("report", "filmstrips, action distribution, plots, report.md") as stage:
        watch = watch_stage(job, ckpt, scores)
        job.timings["total_s"] = job.total_s()
        path = report_stage(job, ckpt, heldout, onpolicy, scores, watch, expert, split, command)
        stage.done(shown(path))
    return path


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S", force=True)
    job = prepare(args)
    try:
        with signals_raise_keyboard_interrupt(signal.SIGTERM):
            path = run_job(job, " ".join(["swinplus-pipeline", *argv]))
    except KeyboardInterrupt:
        stop_all()
        print(
            f"interrupted: the completed stages ({', '.join(job.done) or 'none'}) are kept in {shown(job.out)}; "
            f"continue with\n  {resume_command('swinplus-pipeline', argv)}",
            file=sys.stderr,
        )
        raise SystemExit(130) from None
    print(score_table(path.read_text()))
    print(f"report: {shown(path)} ({job.timings['total_s'] / 60:.1f} min)")


if __name__ == "__main__":
    main()
