"""The main job's data stages: the expert's recording (training episodes and the held-out episode),
the DAgger rounds' recordings, and their conversion to LeRobot datasets. Each stage runs a real console
script (`agc-record`, `agc-to-lerobot`; see `jobs/commands.py`), says so on the console, and records its
result in `job.json` (`run_folder.Job`), which is how `--resume` skips it."""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

from dataset_tools.agc_layout import discard_trajectory, existing_ids

from ...data import screen_cache
from ...game.recorder import SUMMARY_FILE
from ..commands import bin_path, dataset_size, finish, repo_id_of, run, spacing_args, start
from ..console import Stage, bar_progress
from ..recipes import Recipe
from ..run_folder import Job

# The held-out episode's seed and no-op phase: no training episode uses that phase, so its frames
# are not the training episodes' (the report counts the few identical screens left, 2 of 2,798 in
# the default job; see `noop_frames_for`).
HELDOUT_SEED = 500

HELDOUT_PHASE = 3

TRAIN_PHASES = (0, 1, 2)

# Round r of DAgger records with seeds DAGGER_SEED + 100 r + i.
DAGGER_SEED = 10_000

# The probability that the expert presses in a DAgger episode: 0, the policy plays every decision and
# the expert only labels, as in every DAgger round measured (docs/quality.md rows 5, 7, 14, 37-37c).
DAGGER_BETA = 0.0

# The on-policy episodes' seeds: apart from the evaluation's 1000.. and the recordings' (0.., 500, 10000..).
ONPOLICY_SEED = 2000


def record_command(
    root: Path,
    episodes: int,
    seed: int,
    recipe: Recipe,
    *extra: str,
    progress: bool = True,
    game: str = "mspacman",
) -> list[str]:
    cap = ["--max-steps", str(recipe.record_max_steps)] if recipe.record_max_steps else []
    return [
        bin_path("agc-record"),
        "--game",
        game,
        "--episodes",
        str(episodes),
        "--output",
        str(root),
        "--seed",
        str(seed),
        "--workers",
        str(recipe.workers),
        *([] if progress else ["--no-progress"]),
        *cap,
        *extra,
    ]


def convert_command(root: Path, dataset: Path, agc_release: bool, game: str = "mspacman") -> list[str]:
    return [bin_path("agc-to-lerobot"), str(root), "--game", game, "--output", str(dataset)] + [
        "--repo-id",
        repo_id_of(game),
        *spacing_args(agc_release),
    ]


def _pool(job: Job) -> list[str]:
    """agc-record's screen pooling: the recipe's, or single frames where the policy acting was trained
    on an AGC release."""
    return ["--max-pool-frames", str(job.max_pool_frames)]


def read_record_summary(log_text: str) -> dict:
    """The last line `agc-record` prints: scores, frames and who acted over the episodes it recorded."""
    return json.loads(log_text.strip().splitlines()[-1])


def record_stage(job: Job) -> dict:
    """The expert's training episodes (noise, training phases) and the held-out episode, side by side."""
    if (done := job.result("record")) is not None:
        return done
    job.clear(job.demos, job.heldout_demos)  # an interrupted recording starts over
    t0 = time.perf_counter()
    rec = job.recipe
    log = job.logs / "record.log"
    what = f"agc-record, {rec.episodes} expert episodes (noise {rec.noise}) and 1 held-out episode"
    with Stage("record", what, log, bar_progress) as stage:
        phases = ["--noop-phases", ",".join(map(str, TRAIN_PHASES))]
        train = start(
            record_command(
                job.demos,
                rec.episodes,
                job.args.record_seed,
                rec,
                "--noise",
                str(rec.noise),
                *phases,
                *_pool(job),
                game=job.game,
            ),
            log,
            threads=1,
        )
        # The held-out episode is plain expert play (no noise) in its own phase.
        held_recipe = replace(rec, workers=1)
        held_log = job.logs / "record_heldout.log"
        held = start(
            record_command(
                job.heldout_demos,
                1,
                HELDOUT_SEED,
                held_recipe,
                "--noop-phases",
                str(HELDOUT_PHASE),
                *_pool(job),
                progress=False,
                game=job.game,
            ),
            held_log,
            threads=1,
        )
        summary = read_record_summary(finish(train, log))
        read_record_summary(finish(held, held_log))
        stage.done(
            f"{summary['episodes']} episodes, expert mean score {summary['mean_score']:.0f}, "
            f"{summary['training_frames']} training frames ({summary['frozen']} frozen decisions marked)"
        )
    job.timed("record", t0)
    return job.complete("record", summary)


def convert_stage(job: Job, root: Path, dataset: Path, name: str) -> dict:
    if (done := job.result(f"convert_{name}")) is not None:
        return done
    job.clear(dataset)
    t0 = time.perf_counter()
    log = job.logs / f"convert_{name}.log"
    with Stage(
        f"convert {name}", f"agc-to-lerobot {root.name}/ -> {dataset.relative_to(job.out)}/", log
    ) as stage:
        run(convert_command(root, dataset, bool(job.args.agc_root), job.game), log)
        size = dataset_size(dataset)
        # Decoded once here, so that every lerobot-train on it reads its screens from the cache
        # (`stage_env` turns it on) instead of decoding PNGs beside the training step.
        t1 = time.perf_counter()
        cached = screen_cache.ensure(dataset, screen_cache.image_keys(dataset), progress=False) is not None
        note = f", screens cached in {time.perf_counter() - t1:.0f} s" if cached else ""
        stage.done(f"{size['frames']} frames in {size['episodes']} episodes{note}")
    job.timed("convert", t0)
    return job.complete(f"convert_{name}", size)


def dagger_stage(job: Job, r: int, ckpt: Path) -> dict:
    """Record round r: the checkpoint plays (the expert with probability beta), the expert labels."""
    if (done := job.result(f"dagger_round{r}")) is not None:
        return done
    rec = job.recipe
    # An interrupted round leaves whole episodes behind (agc-record removes unfinished ones): drop
    # them, so the round records its episodes from the same ids and seeds again.
    rollback(job.demos, job.game, keep=rec.episodes + (r - 1) * rec.dagger_episodes)
    t0 = time.perf_counter()
    log = job.logs / f"dagger_round{r}.log"
    what = (
        f"agc-record --policy <round {r - 1} checkpoint> --beta {DAGGER_BETA}, {rec.dagger_episodes} episodes"
    )
    with Stage(f"dagger round {r}", what, log, bar_progress) as stage:
        cmd = record_command(
            job.demos, rec.dagger_episodes, DAGGER_SEED + 100 * r, rec, *_pool(job), game=job.game
        )
        cmd += [
            "--policy",
            str(ckpt),
            "--beta",
            str(DAGGER_BETA),
            "--noop-phases",
            ",".join(map(str, TRAIN_PHASES)),
        ]
        summary = read_record_summary(run(cmd, log, threads=1))
        stage.done(
            f"policy-acted mean score {summary['mean_score']:.0f}, {summary['training_frames']} new frames "
            f"labelled by the expert"
        )
    job.timed("dagger_record", t0)
    return job.complete(f"dagger_round{r}", summary)


def onpolicy_stage(job: Job, ckpt: Path) -> dict | None:
    """The last checkpoint plays `onpolicy_episodes` games (seeds ONPOLICY_SEED..) while the expert
    labels every state it reaches (agc-record --policy --beta 0): how often the policy presses what the
    expert would on its own states, against the held-out accuracy on the expert's states. None when the
    recipe plays none."""
    episodes = job.recipe.onpolicy_episodes
    if episodes == 0:
        return None
    if (done := job.result("onpolicy")) is not None:
        return done
    root = job.out / "onpolicy"
    job.clear(root)
    t0 = time.perf_counter()
    log = job.logs / "onpolicy.log"
    seeds = f"seeds {ONPOLICY_SEED}..{ONPOLICY_SEED + episodes - 1}"
    what = f"agc-record --policy <checkpoint> --beta 0, {episodes} episodes on {seeds}, the expert labelling"
    with Stage("on-policy agreement", what, log, bar_progress) as stage:
        cmd = record_command(
            root,
            episodes,
            ONPOLICY_SEED,
            job.recipe,
            *_pool(job),
            "--policy",
            str(ckpt),
            "--beta",
            "0",
            game=job.game,
        )
        summary = read_record_summary(run(cmd, log, threads=1))
        summary["seed"] = ONPOLICY_SEED
        agreement = summary["policy_agreement"]
        stage.done(
            f"agreement {'n/a' if agreement is None else f'{agreement:.3f}'} on {summary['policy_labelled']} "
            f"labelled states, policy mean score {summary['mean_score']:.0f}"
        )
    job.timed("onpolicy", t0)
    return job.complete("onpolicy", summary)


def rollback(root: Path, game: str, keep: int) -> None:
    """Remove the trajectories with ids >= `keep` (and their summary lines) from a recorded root."""
    extra = [i for i in existing_ids(root, game) if i >= keep]
    for i in extra:
        discard_trajectory(root, game, i)
    summary = root / SUMMARY_FILE
    if extra and summary.exists():
        lines = [ln for ln in summary.read_text().splitlines() if json.loads(ln)["traj_id"] < keep]
        summary.write_text("".join(ln + "\n" for ln in lines))
