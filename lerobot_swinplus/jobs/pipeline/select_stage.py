"""Choosing among round 0's candidates: each trained policy plays the same selection games through
`lerobot-eval --env.type=atari` (seeds SELECT_SEED.., apart from the evaluation's, the recordings' and
the on-policy games'), and the job keeps the one with the highest mean score.

Why games and not held-out accuracy: over ten training runs of the default recipe, the mean score on
30 such games correlated 0.92 with the score on the evaluation seeds, and held-out accuracy hardly at
all (docs/quality.md, rows 41-42d)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from ..commands import eval_command, eval_scores, finish, start
from ..console import Games, Stage, games_progress
from ..games import GAMES
from ..run_folder import Job

# Selection games: seeds SELECT_SEED + i. The evaluation plays 1000.., the on-policy stage 2000..,
# the recordings 0.., 500 and 10000..
SELECT_SEED = 3000


def pick(means: list[float]) -> int:
    """The kept candidate: the highest mean selection score, the first of a tie (as `max` keeps it)."""
    return max(range(len(means)), key=means.__getitem__)


def select_stage(job: Job, ckpts: list[Path]) -> dict:
    """Every candidate plays `select_episodes` games (all at once, as the evaluation does), the
    candidates side by side with the machine's cores shared out; returns the selection record:
    each candidate's scores and mean, and the kept candidate's index and checkpoint."""
    if (done := job.result("select")) is not None:
        return done
    args, n, episodes = job.args, len(ckpts), job.recipe.select_episodes
    root = job.out / "select"
    job.clear(root)
    root.mkdir(parents=True)
    t0 = time.perf_counter()
    seeds = f"seeds {SELECT_SEED}..{SELECT_SEED + episodes - 1}"
    logs = [job.logs / f"select_c{k}.log" for k in range(n)]
    games = [root / f"episodes_c{k}" for k in range(n)]
    batch = min(args.eval_batch_size, episodes)
    progress = games_progress(*(Games(f"candidate {k}", games[k], episodes, batch) for k in range(n)))
    what = f"lerobot-eval --env.type=atari of each of the {n} candidates, {episodes} episodes on {seeds}"
    with Stage("select", what, logs[0], progress) as stage:
        threads = max(1, (os.cpu_count() or 1) // n)
        procs = [
            start(
                eval_command(
                    ckpt,
                    root / f"c{k}",
                    episodes,
                    SELECT_SEED,
                    args.max_episode_steps,
                    args.eval_batch_size,
                    episode_log_dir=games[k],
                    max_pool_frames=job.max_pool_frames,
                    task=GAMES[job.game].task,
                ),
                logs[k],
                threads=threads,
            )
            for k, ckpt in enumerate(ckpts)
        ]
        for proc, log in zip(procs, logs, strict=True):
            finish(proc, log)
        scores = [eval_scores(root / f"c{k}") for k in range(n)]
        means = [float(np.mean(s)) for s in scores]
        kept = pick(means)
        stage.done(
            ", ".join(f"candidate {k} {m:.0f}" for k, m in enumerate(means)) + f": keeps candidate {kept}"
        )
    job.timed("select", t0)
    record = {
        "seed": SELECT_SEED,
        "episodes": episodes,
        "scores": scores,
        "means": means,
        "kept": kept,
        "checkpoint": str(ckpts[kept]),
    }
    return job.complete("select", record)
