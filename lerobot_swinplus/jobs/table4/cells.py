"""One Table 4 cell: lerobot-train for a (backbone, training seed) pair, the held-out accuracy of its
checkpoint, its games under lerobot-eval and a model card with those figures; and the reference agents'
scores on the same game seeds; and the cells of a table side by side (`run_cells`). Each cell runs
real console scripts (`jobs/commands.py`) and keeps its result in `<output>/<backbone>/seed<S>/cell.json`,
which is how `--resume` skips it."""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ...game import life_ends
from ...game.episode_log import read_episode_logs
from ...policy.model_card import write_model_card
from ..commands import (
    eval_command,
    eval_scores,
    gather,
    parse_train_log,
    run,
    score_stats,
    screen_pool,
    side_by_side,
    train_command,
)
from ..console import Stage, bar_progress, shown, train_progress
from ..games import GAMES
from ..recipes import playing_policy_args
from ..run_folder import write_json_atomic
from .references import reference_scores

logger = logging.getLogger("swinplus-table4")

# lerobot-train's `--dataset.eval_split`: the last 10 % of the episodes are held out.
EVAL_SPLIT = 0.1

POLICY_RECIPES = ("playing", "paper")

GAME_SEED_MODES = ("spread", "same")

CELL_FILE = "cell.json"

# Under `--docs DIR`: a copy of the run's records (its flags, the reference scores, each finished cell's
# cell.json, no checkpoints), so that `--resume` on a fresh clone, which has no run folder, continues
# the table from the cells committed with the docs. The table takes hours; a session does not.
RECORDS = Path("results") / "cells"

# The paper's four rows, each a `--policy.backbone`.
BACKBONES = ("swinplus", "swin", "vit", "dt")
# Rows beyond the paper's, each a backbone and the flags that make it: Swin+ with its shifts off (the
# same blocks, heads, loss and padding mask, no roll) separates the shifts' augmentation from the conv
# encoder and the padding mask (issue 24). Optional: run with `--backbones ...,swinplus-noshift`.
VARIANTS = {"swinplus-noshift": ("swinplus", ("--policy.shift_size=0",))}
ROWS = BACKBONES + tuple(VARIANTS)


def row_backbone(row: str) -> tuple[str, tuple[str, ...]]:
    """A row's `--policy.backbone` and its own flags beyond the recipe's (VARIANTS; none for the four)."""
    return VARIANTS.get(row, (row, ()))


# Minutes one cell took (train, held-out accuracy, 30 games; one thread, two cells side by side on the
# 2-core machine, forked loader workers): training seed 1 of the 2026-12-18 table. Within a training
# seed the longest cells start first, so the last one does not run alone at the end; the seeds go in
# order, so an interrupted table has whole seeds done (every row of a finished seed can be paired)
# rather than one row done for every seed.
CELL_MINUTES = {"swinplus": 17.7, "swin": 22.5, "vit": 32.4, "dt": 16.6, "swinplus-noshift": 20.2}


# What each backbone's sweep picked, on top of the playing recipe (docs/backbones.md, "The sweep": one
# training seed per point at the table's budget, the best mean score on game seeds 2000-2009, never the
# test seeds). DT without action tokens in its context: with them it copies its last action. Swin+ and
# Swin share one rate (the comparison that isolates the shifts needs the same flags; the shift-off row
# takes Swin+'s): the one with the higher mean of their two points, 1e-3 (1,620 against 1,421 at 3e-4).
SWEPT = {
    "swinplus": ("--policy.optimizer_lr=0.001",),
    "swin": ("--policy.optimizer_lr=0.001",),
    "vit": ("--policy.optimizer_lr=0.0001",),
    "dt": ("--policy.dt_action_dropout=1.0", "--policy.optimizer_lr=0.001"),
}


def policy_args(recipe: str, row: str) -> tuple[str, ...]:
    """The `--policy.*` flags of a cell: the playing recipe's that the row's backbone accepts and its
    sweep's (SWEPT), or none beyond the backbone (the config's defaults are Table 3's), then the row's
    own (VARIANTS)."""
    if recipe not in POLICY_RECIPES:
        raise ValueError(f"`policy_recipe` must be one of {POLICY_RECIPES}, got {recipe!r}")
    backbone, own = row_backbone(row)
    extra = (*playing_policy_args(backbone), *SWEPT.get(backbone, ())) if recipe == "playing" else ()
    return (f"--policy.backbone={backbone}", *extra, *own)


def job_order(backbones: list[str], seeds: list[int]) -> list[tuple[str, int]]:
    """(backbone, seed) cells, seed by seed in the given order, the longest first within a seed
    (CELL_MINUTES)."""
    return [(b, s) for s in seeds for b in sorted(backbones, key=lambda b: -CELL_MINUTES[b])]


def cell_game_seeds(first: int, per_cell: int, seed_index: int, mode: str) -> list[int]:
    """The game seeds played by the checkpoint of the `seed_index`-th training seed.

    `spread`: consecutive blocks (the first training seed plays first..first+per_cell-1, the next the
    block after), so a backbone's checkpoints play each seed of first..first+k*per_cell-1 once between
    them: 3 training seeds x 10 episodes are the 30 seeds 1000-1029 of the project's protocol, at a
    third of the playing time of 30 episodes per checkpoint. `same`: every checkpoint the first block.
    """
    if mode not in GAME_SEED_MODES:
        raise ValueError(f"`game_seeds` must be one of {GAME_SEED_MODES}, got {mode!r}")
    start = first + (seed_index * per_cell if mode == "spread" else 0)
    return list(range(start, start + per_cell))


def record(args: argparse.Namespace, relative: str, obj: dict) -> None:
    """`obj` as `<output>/<relative>`, and with `--docs DIR` also as `DIR/results/cells/<relative>`."""
    write_json_atomic(args.output / relative, obj)
    if args.docs:
        copy = args.docs / RECORDS / relative
        copy.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomic(copy, obj)


def read_cells(spec: str, tool: str) -> tuple[Path, str, list[dict]]:
    """The run folder, row and finished cells of `RUN[:ROW]` (row `swinplus` by default): a
    `swinplus-table4` output, or the records it keeps under `docs/results/`, in seed-folder order.
    Exits naming `tool` and the spec when the row has no cell."""
    run_dir, _, row = spec.partition(":")
    row = row or "swinplus"
    files = sorted(Path(run_dir).glob(f"{row}/seed*/cell.json"))
    if not files:
        raise SystemExit(f"{tool}: {spec!r} holds no {row}/seed*/cell.json")
    return Path(run_dir), row, [json.loads(f.read_text()) for f in files]


def games_pool(args: argparse.Namespace) -> int | None:
    """Every game's `--env.max_pool_frames`: an explicit `--max-pool-frames` (it wins over an AGC root),
    else `commands.screen_pool`'s (1 for an AGC release; None, the env's default, for a recording)."""
    return args.max_pool_frames or screen_pool(args.agc_root)


def cell_flags(args: argparse.Namespace, row: str) -> tuple[str, ...]:
    """The `--policy.*` flags a row's cells train with: policy_args, then the row's `--row-flags`."""
    return policy_args(args.policy_recipe, row) + args.row_extra.get(row, ())


def frame_labels(
    root: Path, columns: tuple[str, ...] = ("episode_index", "frame_index", "action")
) -> list[pd.DataFrame]:
    """Each parquet file's frames (in file order) as `columns`, read without their images; a column of
    one-element arrays (`action`, `next.reward`) holds their elements, `action` as int64 class indices."""
    labels = []
    for f in sorted((root / "data").rglob("*.parquet")):
        df = pd.read_parquet(f, columns=list(columns))
        for name in df.select_dtypes("object").columns:
            df[name] = np.array([np.ravel(a)[0] for a in df[name]])
        if "action" in df:
            df["action"] = df["action"].astype(np.int64)
        labels.append(df)
    return labels


def dataset_fingerprint(root: Path) -> str:
    """16 hex digits of the SHA-256 of `frame_labels`, file by file: the dataset a cell trained on,
    without hashing its images (which the same recording gives)."""
    digest = hashlib.sha256()
    for df in frame_labels(root):
        for column in ("episode_index", "frame_index", "action"):
            digest.update(df[column].to_numpy(np.int64).tobytes())
    return digest.hexdigest()[:16]


def kept_cell_problems(
    args: argparse.Namespace, rows: list[str], per_seed: dict[int, list[int]], dataset: str
) -> list[str]:
    """What differs between each cell a `--resume` would keep and what this code would train and play
    for it: the table's flags are compared on resume, but a row's flags also come from the code
    (`SWEPT`, the playing recipe), which a later checkout may have changed, and on a fresh clone the
    dataset is made again (`dataset`: its `dataset_fingerprint`). Cells recorded before the
    fingerprint existed (2026-12-20) carry none, and only their flags and game seeds are compared."""
    problems = []
    for row in rows:
        flags = list(cell_flags(args, row))
        for seed, game_seeds in per_seed.items():
            path = args.output / row / f"seed{seed}" / CELL_FILE
            if not path.is_file():
                continue
            kept = json.loads(path.read_text())
            if kept["policy_args"] != flags:
                problems.append(f"{row} seed {seed} trained with {kept['policy_args']}, now {flags}")
            if kept["game_seeds"] != game_seeds:
                problems.append(f"{row} seed {seed} played game seeds {kept['game_seeds']}, now {game_seeds}")
            if kept.get("dataset", dataset) != dataset:
                problems.append(
                    f"{row} seed {seed} trained on a dataset with fingerprint {kept['dataset']}, "
                    f"{shown(args.dataset_root)} has {dataset}"
                )
    return problems


def train_one(
    args: argparse.Namespace, backbone: str, seed: int, steps: int, game_seeds: list[int], dataset: str
) -> dict:
    """Train, measure held-out accuracy, play the game, write the model card: one Table 4 cell, which
    records `dataset` (the training data's `dataset_fingerprint`).

    With `--resume`, a cell whose `cell.json` exists is read back instead; any other leftover of the
    cell (an interrupted run's partial training) is removed first. The cell's record is also kept
    under `--docs` (`record`)."""
    run_dir = args.output / backbone / f"seed{seed}"
    if args.resume and (run_dir / CELL_FILE).is_file():
        logger.info("%s seed %d: kept from the interrupted run", backbone, seed)
        return json.loads((run_dir / CELL_FILE).read_text())
    shutil.rmtree(run_dir, ignore_errors=True)
    logs = run_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    log_freq = max(1, steps // 40)
    flags = cell_flags(args, backbone)
    t0 = time.perf_counter()
    name = f"{backbone} seed {seed}"
    # The console names every flag beyond the shared playing recipe: the backbone, the row's
    # (VARIANTS), its sweep's pick (SWEPT) and --row-flags.
    shared = set(playing_policy_args(row_backbone(backbone)[0]))
    shown_flags = " ".join(f for f in flags if f not in shared)
    train_what = f"lerobot-train {shown_flags} --seed={seed}, {steps} steps"
    with Stage(f"{name}: train", train_what, logs / "train.log", train_progress) as stage:
        text = run(
            train_command(
                args.dataset_root,
                run_dir / "train",
                steps,
                args.batch_size,
                seed,
                log_freq,
                flags,
                repo_id=args.repo_id,
                eval_split=EVAL_SPLIT,
                max_pool_frames=games_pool(args),
            ),
            logs / "train.log",
            threads=1,
        )
        curves = parse_train_log(text, log_freq)
        if curves:
            stage.done(f"last loss {curves[-1]['loss']:.3f}, training accuracy {curves[-1]['acc']:.3f}")
    train_s = time.perf_counter() - t0
    ckpt = run_dir / "train" / "checkpoints" / "last" / "pretrained_model"
    heldout_file = run_dir / "heldout.json"
    validation = [sys.executable, "-m", "lerobot_swinplus.jobs.validation", str(ckpt)]
    validation += ["--dataset.root", str(args.dataset_root), "--dataset.repo_id", args.repo_id]
    validation += ["--eval-split", str(EVAL_SPLIT), "--output", str(heldout_file)]
    held_what = "the mean of the heads on lerobot-train's held-out episodes"
    with Stage(f"{name}: held-out accuracy", held_what, logs / "heldout.log", bar_progress) as stage:
        run(validation, logs / "heldout.log", threads=1)
        heldout = json.loads(heldout_file.read_text())
        stage.done(f"{heldout['frames']} frames, mean of heads {heldout['mean']:.3f}")
    eval_dir = run_dir / "eval"
    play_what = (
        f"lerobot-eval --env.type=atari, {len(game_seeds)} games on seeds {game_seeds[0]}..{game_seeds[-1]}"
    )
    with Stage(f"{name}: play", play_what, logs / "eval.log") as stage:
        run(
            eval_command(
                ckpt,
                eval_dir,
                len(game_seeds),
                game_seeds[0],
                args.max_episode_steps,
                episode_log_dir=eval_dir / "episodes",
                max_pool_frames=games_pool(args),
                task=GAMES[args.game].task,
            ),
            logs / "eval.log",
            threads=1,
        )
        scores = eval_scores(eval_dir)
        # What ended each life, from the env's own logs of these games: a lever that scores more
        # should say which failure it removed (stalling in emptied corridors, dithering, ...).
        lives = life_ends.summarise(read_episode_logs(eval_dir / "episodes"), args.game)
        stage.done(f"mean score {np.mean(scores):.0f}, best {max(scores):.0f}")

    stats = score_stats(scores)
    write_model_card(
        ckpt,
        args.repo_id,
        {
            "mean_score": stats["mean"],
            "best_score": stats["max"],
            "score_std": round(stats["std"], 1),
            "episodes": len(scores),
            "heldout_accuracy": round(heldout["mean"], 4),
            "steps": steps,
            "seed": seed,
            "protocol": f"lerobot-eval --env.type=atari, sticky 0.25, seeds {game_seeds[0]}..{game_seeds[-1]}",
        },
        env_name=f"ALE/{GAMES[args.game].task}",
    )
    cell = {
        "backbone": backbone,
        "seed": seed,
        "policy_args": list(flags),
        "game_seeds": game_seeds,
        "dataset": dataset,
        "checkpoint": str(ckpt.relative_to(args.output)),
        "heldout": heldout["mean"],
        "heldout_heads": heldout["heads"],
        "scores": scores,
        "life_ends": lives,
        "curves": curves,
        "train_s": train_s,
        "total_s": time.perf_counter() - t0,
    }
    record(args, f"{backbone}/seed{seed}/{CELL_FILE}", cell)
    return cell


def repeat_fraction(root: Path, episodes: list[int]) -> float:
    """How often the expert's action equals its previous one inside `episodes` (a copy-the-last-
    action predictor's accuracy, which bounds what a context of past actions gives for free)."""
    df = pd.concat(frame_labels(root))
    df = df[df["episode_index"].isin(episodes)]
    a = df["action"].to_numpy()
    e = df["episode_index"].to_numpy()
    same_ep = e[1:] == e[:-1]
    return float(((a[1:] == a[:-1]) & same_ep).sum() / max(same_ep.sum(), 1))


def run_cells(
    args: argparse.Namespace,
    jobs: list[tuple[str, int]],
    steps: int,
    per_seed: dict[int, list[int]],
    dataset: str,
    game_seeds: list[int],
) -> tuple[list[dict], list[float], list[float]]:
    """Every (backbone, seed) cell, `args.jobs` side by side, and the reference agents' scores on
    `game_seeds`: (cells, random, expert). On an error or an interruption the running cells'
    lerobot-train and lerobot-eval are stopped and the queued cells never start, so that nothing of
    the run outlives it (its finished cells stay for `--resume`)."""
    with side_by_side(args.jobs, "cell") as pool:
        futures = [pool.submit(train_one, args, b, s, steps, per_seed[s], dataset) for b, s in jobs]
        # The reference agents play on this thread meanwhile (they are light next to training).
        random_scores, expert_scores = reference_scores(args, game_seeds, record)
        cells = gather(futures)
    return cells, random_scores, expert_scores
