"""The main job's training stages: round 0 (behaviour cloning on the recorded or converted data),
the DAgger rounds that continue from the last checkpoint, and the held-out accuracy of every head.
`lerobot-train` and the validation module run as their own processes (`jobs/commands.py`)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from lerobot.datasets import LeRobotDatasetMetadata

from ..commands import (
    REPO_ID,
    checkpoint_of,
    gather,
    parse_train_log,
    repo_id_of,
    run,
    side_by_side,
    train_command,
)
from ..console import Stage, bar_progress, train_progress
from ..recipes import fast_training_args, merge_policy_args, steps_for
from ..run_folder import Job
from ..validation import heldout_episodes
from .record_stages import convert_stage, dagger_stage, record_stage
from .select_stage import select_stage

# An AGC release has no separately recorded held-out episode: lerobot-train holds out this share.
AGC_EVAL_SPLIT = 0.1


def train_stage(
    job: Job, r: int, steps: int, init: Path | None, eval_split: float = 0.0, candidate: int | None = None
) -> Path:
    """Round r of training: a new policy (r = 0) or continued from `init`; returns its checkpoint.
    `eval_split` holds out lerobot-train's share of episodes (for an AGC release). With `candidate` k,
    one of round 0's candidates (`select_stage`): its own folder and log, training seed
    `train_seed + k`, one thread (the candidates train side by side), and its curves kept with its
    result rather than as the job's."""
    key = f"train_round{r}" + ("" if candidate is None else f"_c{candidate}")
    out = job.train_dir(r, candidate)
    if job.result(key) is not None:
        return checkpoint_of(out)
    job.clear(out)
    t0 = time.perf_counter()
    log_freq = max(1, steps // 25)
    log = job.logs / f"{key}.log"
    source = "--policy.type=swinplus" if init is None else f"--policy.path=<round {r - 1} checkpoint>"
    name = f"train round {r}" + ("" if candidate is None else f", candidate {candidate}")
    # One thread per process: two single-thread processes outrun one with two threads here.
    threads = 1 if job.recipe.train_processes > 1 or candidate is not None else None
    with Stage(name, f"lerobot-train {source}, {steps} steps", log, train_progress) as stage:
        text = run(
            train_command(
                job.dataset(r),
                out,
                steps,
                job.recipe.batch_size,
                job.args.train_seed + r + (candidate or 0),
                log_freq,
                # The fast path for this machine's CPU, under the recipe's and the user's flags; not for
                # candidates, which were measured only against the fast path that also compiled (two runs
                # compiling side by side waited ~190 s); bf16 alone there is unmeasured.
                merge_policy_args(fast_training_args("cpu"), job.recipe.policy_args)
                if job.recipe.fast_training and candidate is None
                else job.recipe.policy_args,
                init=init,
                eval_split=eval_split,
                processes=job.recipe.train_processes,
                max_pool_frames=job.max_pool_frames,
                repo_id=repo_id_of(job.game),
            ),
            log,
            threads=threads,
        )
        first = sum(x["steps"] for x in job.rounds if x["round"] < r)
        rows = parse_train_log(text, log_freq, first_step=first)
        if rows:
            stage.done(f"last loss {rows[-1]['loss']:.3f}, training accuracy {rows[-1]['acc']:.3f}")
    if candidate is not None:
        train_s = time.perf_counter() - t0
        job.complete(key, {"checkpoint": str(checkpoint_of(out)), "curves": rows, "train_s": train_s})
        return checkpoint_of(out)
    job.curves += rows
    job.timed("train", t0)
    job.round(r)["train_s"] = time.perf_counter() - t0
    job.complete(key, str(checkpoint_of(out)))
    return checkpoint_of(out)


def candidates_stage(job: Job, steps: int, split: float) -> Path:
    """Round 0 with `recipe.candidates` > 1: the candidates train side by side (`train_stage` with
    `candidate`, in threads), play the selection games (`select_stage`), and the job goes on with the
    best one: returns its checkpoint. Round 0's row records every candidate, and the job's training
    curves become the kept one's."""
    n = job.recipe.candidates
    t0 = time.perf_counter()
    with side_by_side(n, "candidate") as pool:
        ckpts = gather([pool.submit(train_stage, job, 0, steps, None, split, k) for k in range(n)])
    row = job.round(0)
    # Side by side, round 0 lasts as long as its slowest candidate (each one's time is in job.json, so
    # a resumed job keeps those of the candidates trained before the interruption).
    row["train_s"] = max(job.result(f"train_round0_c{k}")["train_s"] for k in range(n))
    job.timed("train", t0)
    chosen = select_stage(job, ckpts)
    row["candidates"] = [
        {"train_seed": job.args.train_seed + k, "select_mean": m, "kept": k == chosen["kept"]}
        for k, m in enumerate(chosen["means"])
    ]
    row["select"] = {"seed": chosen["seed"], "episodes": chosen["episodes"]}
    job.curves = list(job.result(f"train_round0_c{chosen['kept']}")["curves"])
    job.save()
    return Path(chosen["checkpoint"])


def _train_time(job: Job, r: int) -> dict:
    """A completed round's training time, kept when its row is rebuilt on `--resume`."""
    old = [x for x in job.rounds if x["round"] == r and "train_s" in x]
    return {"train_s": old[0]["train_s"]} if old else {}


def split_episodes(dataset: Path, split: float) -> tuple[list[int], list[int]]:
    """Episode lengths of `dataset` and the episodes lerobot-train holds out for `split`, from one read
    of its metadata."""
    meta = LeRobotDatasetMetadata(REPO_ID, root=dataset)  # read from `root`: the id is only a name
    return list(meta.episodes["length"]), heldout_episodes(meta, split)


def _train_frames(dataset: Path, split: float) -> int:
    lengths, held = split_episodes(dataset, split)
    return sum(n for e, n in enumerate(lengths) if e not in held)


def behaviour_cloning_stage(job: Job) -> tuple[Path, dict | None, float]:
    """Round 0 of the job: record (or take the AGC release), convert, train from scratch.
    Returns the checkpoint, the recording summary (None for an AGC release) and lerobot-train's
    held-out share (0 when a held-out episode was recorded apart)."""
    if job.args.agc_root:
        size = convert_stage(job, job.demos, job.dataset(0), "round0")
        expert = None
    else:
        expert = record_stage(job)
        convert_stage(job, job.heldout_demos, job.heldout_dataset, "heldout")
        size = convert_stage(job, job.demos, job.dataset(0), "round0")
    split = AGC_EVAL_SPLIT if job.args.agc_root else 0.0
    frames = size["frames"] if not split else _train_frames(job.dataset(0), split)
    steps = job.recipe.steps or steps_for(frames, job.recipe.epochs, job.recipe.effective_batch_size)
    job.set_round({"round": 0, "frames": frames, "new_frames": frames, "steps": steps, **_train_time(job, 0)})
    if job.recipe.candidates > 1:
        return candidates_stage(job, steps, split), expert, split
    return train_stage(job, 0, steps, init=None, eval_split=split), expert, split


def dagger_round_stage(job: Job, r: int, ckpt: Path) -> Path:
    """DAgger round r: the latest policy plays, the expert labels, the data grow, training continues."""
    played = dagger_stage(job, r, ckpt)
    # DAgger's aggregation: the round trains on every episode recorded so far, expert and policy alike.
    size = convert_stage(job, job.demos, job.dataset(r), f"round{r}")
    job.set_round(
        {
            "round": r,
            "frames": size["frames"],
            "new_frames": played["training_frames"],
            "steps": job.recipe.dagger_steps,
            "played": played,
            **_train_time(job, r),
        }
    )
    return train_stage(job, r, job.recipe.dagger_steps, init=ckpt)


def heldout_stage(job: Job, ckpt: Path, split: float) -> dict:
    """Held-out accuracy of every head (`python -m lerobot_swinplus.jobs.validation`): on the episode
    recorded apart, or on lerobot-train's held-out split of an AGC release."""
    if (done := job.result("heldout")) is not None:
        return done
    t0 = time.perf_counter()
    dataset, share = (job.dataset(0), split) if job.args.agc_root else (job.heldout_dataset, 1.0)
    log, result = job.logs / "heldout.log", job.logs / "heldout.json"
    cmd = [sys.executable, "-m", "lerobot_swinplus.jobs.validation", str(ckpt), f"--dataset.root={dataset}"]
    cmd += [f"--dataset.repo_id={repo_id_of(job.game)}", "--eval-split", str(share), "--output", str(result)]
    where = "lerobot-train's held-out episodes" if job.args.agc_root else "the held-out expert episode"
    with Stage(
        "held-out accuracy", f"every head of the last checkpoint on {where}", log, bar_progress
    ) as stage:
        run(cmd, log)
        heldout = json.loads(result.read_text())
        stage.done(f"{heldout['frames']} frames, mean of heads {heldout['mean']:.3f}")
    job.timed("heldout", t0)
    return job.complete("heldout", heldout)
