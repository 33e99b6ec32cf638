"""Table 4 of the paper on our data: every backbone, the same split, budget, seeds and game protocol.

    swinplus-table4 --dataset.root runs/main/data/round0 --output runs/table4 --docs docs

For each backbone (`swinplus`, `swin`, `vit`, `dt`) and each training seed it runs
`lerobot-train --policy.type=swinplus --policy.backbone=B --seed=S` on the same dataset and
held-out split, with the main job's playing policy flags (`--policy-recipe playing`, the default:
two frames, dropout 0.1, cosine schedule, no per-token LayerNorm where the backbone has that switch)
or the paper's Table 3 configuration (`--policy-recipe paper`: one frame, LayerNorm, dropout 0.5).
It measures the held-out accuracy of the mean of the heads (`python -m lerobot_swinplus.jobs.validation`),
plays `lerobot-eval --env.type=atari` on the same game seeds, and writes a model card with those
figures into the checkpoint (a hub-format folder).
A random agent (and the expert, unless a main-job report on the same seeds is given) gives the
reference rows on the same game seeds: served from the baseline cache where it holds those games
(`baseline_cache`: the same scores, keyed on everything they depend on), else played. `--jobs`
runs (backbone, seed) pairs side by side, one CPU thread each. Each finished cell is kept as
`<backbone>/seed<S>/cell.json`: `--resume` continues an interrupted run from the cells it completed
(a 30-cell table takes longer than a session here). With `--docs DIR` the records are also kept under
`DIR/results/cells/` (no checkpoints), so that `--resume --docs DIR` continues on a fresh clone.

Output: `<output>/results.md` (and, with `--docs DIR`, `DIR/results.md` plus its plots in
`DIR/results/`), `<output>/results.json`, the runs under `<output>/<backbone>/seed<S>/`.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import platform
import shutil
import signal
import sys
import time
from pathlib import Path

from lerobot.datasets import LeRobotDatasetMetadata

from dataset_tools.cli_signals import signals_raise_keyboard_interrupt

from ..commands import (
    agc_release_problem,
    bin_path,
    repo_id_of,
    resume_command,
    run,
    score_stats,
    screens,
    spacing_args,
)
from ..console import Stage, shown
from ..games import GAMES, game_problem
from ..recipes import SCALES
from ..run_folder import changed_flags, flag_values
from ..validation import heldout_episodes
from .cells import (
    BACKBONES,
    EVAL_SPLIT,
    GAME_SEED_MODES,
    POLICY_RECIPES,
    RECORDS,
    ROWS,
    cell_game_seeds,
    dataset_fingerprint,
    games_pool,
    job_order,
    kept_cell_problems,
    record,
    repeat_fraction,
    run_cells,
)
from .references import reference_expert
from .results import render

logger = logging.getLogger("swinplus-table4")

STATE_FILE = "table4.json"

# Flags that do not change a cell's figures (a resumed run may change them).
NOT_COMPARED = ("output", "overwrite", "resume", "jobs", "docs", "render_only", "row_extra")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swinplus-table4", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--dataset.root", dest="dataset_root", type=Path, default=Path("runs/main/data/round0")
    )
    parser.add_argument("--dataset.repo_id", dest="repo_id", help="default: local/<game>")
    parser.add_argument(
        "--game",
        default="mspacman",
        help="the AGC game the dataset holds and the checkpoints play (default mspacman; docs/games.md)",
    )
    parser.add_argument(
        "--agc-root",
        type=Path,
        help="convert this AGC release's --game trajectories (agc-to-lerobot, one frame per 4-frame "
        "decision) and use them as the dataset",
    )
    parser.add_argument("--output", type=Path, default=Path("runs/table4"))
    parser.add_argument(
        "--backbones",
        default=",".join(BACKBONES),
        help=f"comma-separated rows: the paper's {', '.join(BACKBONES)} (default), and "
        f"{', '.join(ROWS[len(BACKBONES) :])} (Swin+ with its shifts off)",
    )
    parser.add_argument("--seeds", default="1,2,3", help="training seeds, comma-separated (>= 3 for Table 4)")
    parser.add_argument(
        "--policy-recipe",
        choices=POLICY_RECIPES,
        default="playing",
        help="playing: the main job's policy flags (default); paper: Table 3's configuration",
    )
    parser.add_argument(
        "--row-flags",
        action="append",
        default=[],
        metavar="ROW=FLAGS",
        help="more --policy.* flags for one row, space-separated, after the recipe's (repeatable): how a "
        "backbone's sweep tries a learning rate, e.g. 'vit=--policy.optimizer_lr=0.001'",
    )
    parser.add_argument("--epochs", type=float, help="training epochs per run (instead of --steps)")
    parser.add_argument(
        "--steps",
        type=int,
        help=f"training steps per run (default: the main job's, {SCALES['default'].steps})",
    )
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--eval-episodes", type=int, default=10, help="game episodes per checkpoint")
    parser.add_argument(
        "--game-seeds",
        choices=GAME_SEED_MODES,
        default="spread",
        help="spread (default): training seed i plays the i-th block of --eval-episodes game seeds, so "
        "each backbone plays --seed.. once over its seeds; same: every checkpoint plays the first block",
    )
    parser.add_argument("--seed", type=int, default=1000, help="first game seed (lerobot-eval's --seed)")
    parser.add_argument("--max-episode-steps", type=int, help="cap on env steps per episode")
    parser.add_argument(
        "--max-pool-frames",
        type=int,
        help="the games' --env.max_pool_frames, for a dataset recorded with agc-record --max-pool-frames N "
        "(default: the env's; 1 with --agc-root)",
    )
    parser.add_argument(
        "--reference-report",
        type=Path,
        help="a swinplus-pipeline report.json played on the same seeds: take the expert's scores from it",
    )
    parser.add_argument("--jobs", type=int, default=2, help="(backbone, seed) runs side by side")
    parser.add_argument("--docs", type=Path, help="also write DIR/results.md and DIR/results/*.png")
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument(
        "--resume", action="store_true", help="continue an interrupted run: keep the cells it completed"
    )
    parser.add_argument(
        "--render-only", action="store_true", help="redo plots and results.md from <output>/results.json"
    )
    return parser


def _fail(message: str) -> SystemExit:
    return SystemExit(f"swinplus-table4: error: {message}")


def parse_seeds(text: str, flag: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise _fail(f"{flag} must be integers, comma-separated, got {text!r}") from None
    if not seeds:
        raise _fail(f"{flag} is empty")
    return seeds


def parse_row_flags(items: list[str], backbones: list[str]) -> dict[str, tuple[str, ...]]:
    """`--row-flags ROW=FLAGS` items -> {row: flags}; each row must be one of the run's, each flag a
    `--policy.NAME=VALUE`."""
    extra: dict[str, tuple[str, ...]] = {}
    for item in items:
        row, sep, text = item.partition("=")
        if not sep or row not in backbones:
            raise _fail(f"--row-flags {item!r}: expected ROW=FLAGS with ROW one of --backbones {backbones}")
        flags = tuple(text.split())
        bad = [f for f in flags if not (f.startswith("--policy.") and "=" in f)]
        if bad or not flags:
            raise _fail(f"--row-flags {item!r}: each flag must be --policy.NAME=VALUE, got {bad or text!r}")
        extra[row] = extra.get(row, ()) + flags
    return extra


def check_inputs(args: argparse.Namespace, backbones: list[str], seeds: list[int]) -> dict[int, list[int]]:
    """Refuse every bad input before anything is written or deleted (`--overwrite` included) and before
    the first cell trains: the flags, the dataset (or the AGC release) and the reference report.
    Returns each training seed's game seeds."""
    unknown = set(backbones) - set(ROWS)
    if unknown or not backbones:
        raise _fail(f"unknown backbone(s) {sorted(unknown)}; choose from {', '.join(ROWS)}")
    args.row_extra = parse_row_flags(args.row_flags, backbones)
    if args.steps is not None and args.epochs is not None:
        raise _fail("pass --steps or --epochs, not both")
    for name in ("steps", "epochs", "batch_size", "eval_episodes", "jobs", "max_episode_steps"):
        value = getattr(args, name)
        if value is not None and value <= 0:
            raise _fail(f"--{name.replace('_', '-')} must be > 0, got {value}")
    if args.resume and args.overwrite:
        raise _fail("--resume and --overwrite exclude each other")
    # Every table plays the expert beside the checkpoints, so the game needs one, whatever the data.
    if problem := game_problem(args.game, agc_release=False):
        raise _fail(problem)
    args.repo_id = args.repo_id or repo_id_of(args.game)
    args.max_episode_steps = GAMES[args.game].eval_steps(args.max_episode_steps)
    if args.agc_root:
        if problem := agc_release_problem(args.agc_root, args.game):
            raise _fail(problem)
    elif not (args.dataset_root / "meta" / "info.json").is_file():
        raise _fail(
            f"--dataset.root {shown(args.dataset_root)} is not a LeRobot dataset (no meta/info.json): run "
            "swinplus-pipeline first, or pass --dataset.root DIR / --agc-root DIR"
        )
    per_seed = {
        s: cell_game_seeds(args.seed, args.eval_episodes, i, args.game_seeds) for i, s in enumerate(seeds)
    }
    if args.reference_report is not None:
        game_seeds = sorted({g for gs in per_seed.values() for g in gs})
        try:
            reference_expert(args.reference_report, game_seeds)
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise _fail(f"--reference-report {shown(args.reference_report)}: {e}") from None
    return per_seed


def convert_agc(args: argparse.Namespace) -> None:
    """The AGC release as `<output>/dataset`, one frame per env decision (`spacing_args`), as the
    main job converts it."""
    if args.resume and (args.dataset_root / "meta" / "info.json").is_file():
        return
    shutil.rmtree(args.dataset_root, ignore_errors=True)
    with Stage(
        "convert", f"agc-to-lerobot {shown(args.agc_root)} ({args.game})", args.output / "convert.log"
    ) as stage:
        run(
            [
                bin_path("agc-to-lerobot"),
                str(args.agc_root),
                "--game",
                args.game,
                "--output",
                str(args.dataset_root),
            ]
            + ["--repo-id", args.repo_id, *spacing_args(agc_release=True)],
            args.output / "convert.log",
        )
        stage.done(shown(args.dataset_root))


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S", force=True)
    backbones = [b for b in args.backbones.split(",") if b]
    seeds = parse_seeds(args.seeds, "--seeds")
    args.output = args.output.resolve()
    if args.render_only:
        results = args.output / "results.json"
        if not results.is_file():
            raise _fail(f"--render-only: {shown(results)} does not exist (run the table first)")
        info = json.loads(results.read_text())
        if "heldout_repeat_fraction" not in info and (args.dataset_root / "data").is_dir():
            info["heldout_repeat_fraction"] = repeat_fraction(args.dataset_root, info["heldout_episodes"])
        render(info, args.output, args.docs)
        return
    per_seed = check_inputs(args, backbones, seeds)
    prepare_output(args)
    t_start = time.perf_counter()

    if args.agc_root:
        args.dataset_root = args.output / "dataset"
        convert_agc(args)
    args.dataset_root = args.dataset_root.resolve()
    dataset = dataset_fingerprint(args.dataset_root)
    if args.resume and (problems := kept_cell_problems(args, backbones, per_seed, dataset)):
        raise _fail(
            "--resume: cells kept from the interrupted run differ from what this code runs: "
            + "; ".join(problems)
        )
    meta = LeRobotDatasetMetadata(args.repo_id, root=args.dataset_root)
    held = heldout_episodes(meta, EVAL_SPLIT)
    lengths = list(meta.episodes["length"])
    train_frames = sum(n for e, n in enumerate(lengths) if e not in held)
    if args.epochs is not None:
        steps = max(1, math.ceil(args.epochs * train_frames / args.batch_size))
    else:
        steps = args.steps or SCALES["default"].steps
    game_seeds = sorted({g for gs in per_seed.values() for g in gs})

    try:
        with signals_raise_keyboard_interrupt(signal.SIGTERM):
            cells, random_scores, expert_scores = run_cells(
                args, job_order(backbones, seeds), steps, per_seed, dataset, game_seeds
            )
    except KeyboardInterrupt:
        print(
            f"interrupted: the finished cells are kept in {shown(args.output)}; continue with\n  "
            f"{resume_command('swinplus-table4', sys.argv[1:] if argv is None else argv)}",
            file=sys.stderr,
        )
        raise SystemExit(130) from None
    cells.sort(key=lambda c: (seeds.index(c["seed"]), backbones.index(c["backbone"])))

    info = {
        "command": " ".join(["swinplus-table4", *(argv if argv is not None else sys.argv[1:])]),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores, Python {platform.python_version()}",
        "dataset": f"`{args.repo_id}` at {args.dataset_root.name}/",
        "frames": meta.total_frames,
        "episodes": meta.total_episodes,
        "heldout_episodes": held,
        "steps": steps,
        "batch_size": args.batch_size,
        "policy_recipe": args.policy_recipe,
        "epochs": steps * args.batch_size / train_frames,
        "seeds": seeds,
        "episodes_per_ckpt": args.eval_episodes,
        "protocol": f"ALE {GAMES[args.game].task} through `lerobot-eval --env.type=atari` (frameskip 4, sticky actions "
        f"0.25, {screens(games_pool(args))}, to game over), game seeds {game_seeds[0]}..{game_seeds[-1]} for every backbone and agent"
        + (
            f" (training seed i's checkpoint plays the i-th block of {args.eval_episodes})"
            if args.game_seeds == "spread" and len(seeds) > 1
            else ""
        ),
        "reference": {"random": score_stats(random_scores), "expert": score_stats(expert_scores)},
        "reference_scores": {"random": random_scores, "expert": expert_scores},
        "expert_from": str(args.reference_report) if args.reference_report else None,
        "cells": cells,
        "wall_s": time.perf_counter() - t_start,
        "jobs": args.jobs,
    }
    info["heldout_repeat_fraction"] = repeat_fraction(args.dataset_root, held)
    (args.output / "results.json").write_text(json.dumps(info, indent=1))
    render(info, args.output, args.docs)
    logger.info("done in %.1f min: %s", info["wall_s"] / 60, shown(args.output / "results.json"))


def prepare_output(args: argparse.Namespace) -> None:
    """An empty output folder, or with `--resume` the interrupted run's (same flags, named if not).

    With `--resume --docs DIR` and no run folder (a fresh clone), the folder is rebuilt from the records
    kept under DIR (`cells.RECORDS`: flags, reference scores, finished cells). A new run with `--docs`
    starts those records afresh."""
    state = args.output / STATE_FILE
    records = args.docs / RECORDS if args.docs else None
    if args.resume:
        source = state
        if not state.is_file() and records is not None and (records / STATE_FILE).is_file():
            source = records / STATE_FILE
        if not source.is_file():
            raise _fail(f"--resume: {shown(args.output)} holds no {STATE_FILE} (run without --resume)")
        differ = changed_flags(json.loads(source.read_text()), flag_values(args, NOT_COMPARED))
        if differ:
            raise _fail("--resume: flags differ from the interrupted run's: " + "; ".join(differ))
        if source != state:
            shutil.copytree(records, args.output, dirs_exist_ok=True)
            kept = len(list(records.glob("*/seed*/cell.json")))
            logger.info("continuing from the %d cell(s) kept in %s", kept, shown(records))
        return
    if args.output.exists() and any(args.output.iterdir()):
        if not args.overwrite:
            raise _fail(
                f"{shown(args.output)} is not empty (pass --overwrite to replace it, or --resume to continue it)"
            )
        shutil.rmtree(args.output)
    args.output.mkdir(parents=True, exist_ok=True)
    if records is not None:
        shutil.rmtree(records, ignore_errors=True)
    record(args, STATE_FILE, flag_values(args, NOT_COMPARED))


if __name__ == "__main__":
    main()
