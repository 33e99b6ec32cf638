"""The main job's stages, in order: record, convert, train (round 0), DAgger rounds, held-out
accuracy, evaluation, and what the report is made of. Each stage runs a real console script (see
`stages.py`, shared with `swinplus-table4`), says so on the console, and records its result in
`job.json` (`pipeline_job.Job`), which is how `--resume` skips it."""

from __future__ import annotations

import json
import logging
import os
import platform
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from . import baseline_cache
from .console import Games, Stage, bar_progress, games_progress, train_progress
from .pipeline_job import Job
from .recipes import Recipe, fast_training_args, merge_policy_args, steps_for
from .report import plot_curves, plot_scores, write_report
from .stages import (
    REPO_ID,
    baseline_scores,
    bin_path,
    checkpoint_of,
    dataset_size,
    eval_command,
    eval_scores,
    finish,
    parse_train_log,
    quiet_emulator,
    run,
    score_stats,
    start,
    train_command,
)

logger = logging.getLogger("swinplus")

GAME = "mspacman"

# The held-out episode's seed and no-op phase: no training episode uses that phase, so its frames
# are not the training episodes' (the report counts the few identical screens left, 2 of 2,798 in
# the default job; see `noop_frames_for`).
HELDOUT_SEED = 500
HELDOUT_PHASE = 3
TRAIN_PHASES = (0, 1, 2)

# An AGC release has no separately recorded held-out episode: lerobot-train holds out this share.
AGC_EVAL_SPLIT = 0.1

# Round r of DAgger records with seeds DAGGER_SEED + 100 r + i.
DAGGER_SEED = 10_000


def record_command(
    root: Path, episodes: int, seed: int, recipe: Recipe, *extra: str, progress: bool = True
) -> list[str]:
    cap = ["--max-steps", str(recipe.record_max_steps)] if recipe.record_max_steps else []
    if recipe.noop_max is not None:
        cap += ["--noop-max", str(recipe.noop_max)]
    if recipe.keep_frozen:
        cap += ["--keep-frozen"]
    return [
        bin_path("agc-record"),
        "--game",
        GAME,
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


def convert_command(
    root: Path, dataset: Path, fps: int | None, trajectories: list[int] | None = None
) -> list[str]:
    fps_args = ["--fps", str(fps)] if fps else []
    ids = ["--trajectories", ",".join(map(str, trajectories))] if trajectories is not None else []
    return [bin_path("agc-to-lerobot"), str(root), "--game", GAME, "--output", str(dataset)] + [
        "--repo-id",
        REPO_ID,
        *fps_args,
        *ids,
    ]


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
                job.demos, rec.episodes, job.args.record_seed, rec, "--noise", str(rec.noise), *phases
            ),
            log,
            threads=1,
        )
        # The held-out episode is always plain expert play in its own phase, whatever the ablation.
        held_recipe = replace(rec, workers=1, noop_max=None, keep_frozen=False)
        held_log = job.logs / "record_heldout.log"
        held = start(
            record_command(
                job.heldout_demos,
                1,
                HELDOUT_SEED,
                held_recipe,
                "--noop-phases",
                str(HELDOUT_PHASE),
                progress=False,
            ),
            held_log,
            threads=1,
        )
        summary = read_record_summary(finish(train, log))
        read_record_summary(finish(held, held_log))
        stage.done(
            f"{summary['episodes']} episodes, expert mean score {summary['mean_score']:.0f}, "
            f"{summary['training_frames']} training frames ({summary['frozen']} frozen decisions "
            + ("kept with the held press)" if rec.keep_frozen else "marked NOOP)")
        )
    job.timed("record", t0)
    return job.complete("record", summary)


def convert_stage(
    job: Job, root: Path, dataset: Path, name: str, trajectories: list[int] | None = None
) -> dict:
    if (done := job.result(f"convert_{name}")) is not None:
        return done
    job.clear(dataset)
    t0 = time.perf_counter()
    fps = None if job.args.agc_root and root == job.demos else 15  # one row per 4-frame decision
    log = job.logs / f"convert_{name}.log"
    with Stage(
        f"convert {name}", f"agc-to-lerobot {root.name}/ -> {dataset.relative_to(job.out)}/", log
    ) as stage:
        run(convert_command(root, dataset, fps, trajectories), log)
        size = dataset_size(dataset)
        stage.done(f"{size['frames']} frames in {size['episodes']} episodes")
    job.timed("convert", t0)
    return job.complete(f"convert_{name}", size)


def train_stage(job: Job, r: int, steps: int, init: Path | None, eval_split: float = 0.0) -> Path:
    """Round r of training: a new policy (r = 0) or continued from `init`; returns its checkpoint.
    `eval_split` holds out lerobot-train's share of episodes (for an AGC release)."""
    if job.result(f"train_round{r}") is not None:
        return checkpoint_of(job.train_dir(r))
    job.clear(job.train_dir(r))
    t0 = time.perf_counter()
    log_freq = max(1, steps // 25)
    log = job.logs / f"train_round{r}.log"
    source = "--policy.type=swinplus" if init is None else f"--policy.path=<round {r - 1} checkpoint>"
    with Stage(f"train round {r}", f"lerobot-train {source}, {steps} steps", log, train_progress) as stage:
        text = run(
            train_command(
                job.dataset(r),
                job.train_dir(r),
                steps,
                job.recipe.batch_size,
                job.args.train_seed + r,
                log_freq,
                # The fast path for this machine's CPU, under the recipe's and the user's flags.
                merge_policy_args(fast_training_args("cpu"), job.recipe.policy_args)
                if job.recipe.fast_training
                else job.recipe.policy_args,
                init=init,
                eval_split=eval_split,
                processes=job.recipe.train_processes,
            ),
            log,
            # One thread per process: two single-thread processes outrun one with two threads here.
            threads=1 if job.recipe.train_processes > 1 else None,
        )
        first = sum(x["steps"] for x in job.rounds if x["round"] < r)
        rows = parse_train_log(text, log_freq, first_step=first)
        job.curves += rows
        if rows:
            stage.done(f"last loss {rows[-1]['loss']:.3f}, training accuracy {rows[-1]['acc']:.3f}")
    job.timed("train", t0)
    job.round(r)["train_s"] = time.perf_counter() - t0
    job.complete(f"train_round{r}", str(checkpoint_of(job.train_dir(r))))
    return checkpoint_of(job.train_dir(r))


def dagger_stage(job: Job, r: int, ckpt: Path) -> dict:
    """Record round r: the checkpoint plays (the expert with probability beta), the expert labels."""
    if (done := job.result(f"dagger_round{r}")) is not None:
        return done
    rec = job.recipe
    # An interrupted round leaves whole episodes behind (agc-record removes unfinished ones): drop
    # them, so the round records its episodes from the same ids and seeds again.
    rollback(job.demos, GAME, keep=rec.episodes + (r - 1) * rec.dagger_episodes)
    t0 = time.perf_counter()
    log = job.logs / f"dagger_round{r}.log"
    what = f"agc-record --policy <round {r - 1} checkpoint> --beta {rec.dagger_beta}, {rec.dagger_episodes} episodes"
    with Stage(f"dagger round {r}", what, log, bar_progress) as stage:
        cmd = record_command(job.demos, rec.dagger_episodes, DAGGER_SEED + 100 * r, rec)
        cmd += [
            "--policy",
            str(ckpt),
            "--beta",
            str(rec.dagger_beta),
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


def _train_time(job: Job, r: int) -> dict:
    """A completed round's training time, kept when its row is rebuilt on `--resume`."""
    old = [x for x in job.rounds if x["round"] == r and "train_s" in x]
    return {"train_s": old[0]["train_s"]} if old else {}


def rollback(root: Path, game: str, keep: int) -> None:
    """Remove the trajectories with ids >= `keep` (and their summary lines) from a recorded root."""
    from dataset_tools.agc_record import SUMMARY_FILE, discard_trajectory, existing_ids

    extra = [i for i in existing_ids(root, game) if i >= keep]
    for i in extra:
        discard_trajectory(root, game, i)
    summary = root / SUMMARY_FILE
    if extra and summary.exists():
        lines = [ln for ln in summary.read_text().splitlines() if json.loads(ln)["traj_id"] < keep]
        summary.write_text("".join(ln + "\n" for ln in lines))


def round_trajectories(recorded: list[int], expert_episodes: int, keep: int | None) -> list[int] | None:
    """The trajectory ids a DAgger round trains on: every DAgger episode (ids after the first
    `expert_episodes`) and `keep` expert episodes spread evenly over the recorded ones; None = all."""
    if keep is None:
        return None
    expert = [i for i in recorded if i < expert_episodes]
    picked = (
        [expert[round(k * (len(expert) - 1) / max(1, keep - 1))] for k in range(keep)]
        if keep > 1
        else expert[:1]
    )
    return sorted(set(picked)) + [i for i in recorded if i >= expert_episodes]


def evaluate_stage(job: Job, ckpt: Path) -> dict[str, list[float]]:
    """lerobot-eval on the evaluation seeds; the random agent and the expert meanwhile, same seeds,
    each game served from the baseline cache when it holds that game (`baseline_cache`). Every game
    played logs itself under `<output>/episodes/<agent>/` (for `watch_stage`)."""
    if (done := job.result("evaluate")) is not None:
        return done
    t0 = time.perf_counter()
    args = job.args
    eval_dir = job.out / "eval"
    job.clear(eval_dir, job.out / "episodes")
    seeds = [args.seed + i for i in range(args.eval_episodes)]
    plan = _baseline_plan(job)
    to_play = {agent: baseline_cache.missing(agent, s, env) for agent, (s, env) in plan.items()}
    n_all, n_play = sum(len(s) for s, _ in plan.values()), sum(map(len, to_play.values()))
    if n_play == 0:
        baselines = "the random agent's and the expert's scores on the same seeds from the baseline cache"
    else:
        served = f" ({n_all - n_play} of {n_all} games from the baseline cache)" if n_play < n_all else ""
        baselines = f"the random agent and the expert on the same seeds meanwhile{served}"
    what = (
        f"lerobot-eval --env.type=atari, {args.eval_episodes} episodes on seeds {seeds[0]}..{seeds[-1]}; "
        + baselines
    )
    progress = games_progress(
        Games(
            "policy",
            job.episode_logs("policy"),
            args.eval_episodes,
            min(args.eval_batch_size, args.eval_episodes),
        ),
        Games("random", job.episode_logs("random"), len(to_play["random"])),
        # The expert plays after the random agent: its pace is read from its own finished games.
        Games(
            "expert",
            job.episode_logs("expert"),
            len(to_play["expert"]),
            paced_from_first=bool(to_play["random"]),
        ),
    )
    quiet_emulator()
    with Stage("evaluate", what, job.logs / "eval.log", progress) as stage:
        scores = _play_all(job, ckpt, eval_dir, plan, played_beside=n_play > 0)
        stats = {
            name: score_stats(scores[k])
            for name, k in (("swinplus", "policy"), ("random", "random"), ("expert", "expert"))
        }
        stage.done(
            ", ".join(f"{name} {st['mean']:.0f} +- {st['std']:.0f}" for name, st in stats.items())
            + (f"; {n_all - n_play} of {n_all} baseline games from the cache" if n_play < n_all else "")
        )
    job.timed("eval", t0)
    return job.complete("evaluate", scores)


def _baseline_plan(job: Job) -> dict[str, tuple[list[int], dict]]:
    """Each baseline agent's seeds (the evaluation's; the expert's maybe the first `--expert-episodes`)
    and game settings (the evaluation's cap on env steps, if any)."""
    args = job.args
    seeds = [args.seed + i for i in range(args.eval_episodes)]
    cap = {"max_episode_steps": args.max_episode_steps} if args.max_episode_steps else {}
    return {
        "random": (seeds, cap),
        "expert": (seeds[: args.expert_episodes] if args.expert_episodes else seeds, cap),
    }


def _play_all(
    job: Job, ckpt: Path, eval_dir: Path, plan: dict[str, tuple[list[int], dict]], played_beside: bool
) -> dict[str, list[float]]:
    args = job.args
    proc = start(
        eval_command(
            ckpt,
            eval_dir,
            args.eval_episodes,
            args.seed,
            args.max_episode_steps,
            args.eval_batch_size,
            episode_log_dir=job.episode_logs("policy"),
        ),
        job.logs / "eval.log",
        # Baselines still to play use the other core; when the cache serves them all, lerobot-eval
        # gets every core.
        threads=1 if played_beside else None,
    )
    # The expert in one process: lerobot-eval is the critical path beside it. In a run with two expert
    # processes beside it, it took 432 s instead of ~200 (docs/performance.md).
    scores = {
        agent: baseline_scores(
            agent, seeds, {**env, "episode_log_dir": job.episode_logs(agent)}, progress=False
        )
        for agent, (seeds, env) in plan.items()
    }
    finish(proc, job.logs / "eval.log")
    return {"policy": eval_scores(eval_dir), **scores}


def watch_stage(job: Job, ckpt: Path, scores: dict[str, list[float]]) -> dict:
    """Filmstrips of the policy's best and worst evaluated episodes, its action distribution next to
    the expert's and the random agent's on the same seeds, and lerobot-eval's videos, from the episode
    logs the envs wrote during `evaluate_stage` (and, for a baseline game served from the cache, from
    its cache entry's action counts)."""
    from .envs.episode_log import read_episode_logs
    from .report import plot_actions, plot_filmstrip

    seeds = [job.args.seed + i for i in range(job.args.eval_episodes)]
    logs = {agent: read_episode_logs(job.episode_logs(agent)) for agent in ("policy", "expert", "random")}
    policy = logs["policy"]
    # The env's own sum of rewards must be lerobot-eval's score for the same seed.
    mismatch = [
        s for s, sc in zip(seeds, scores["policy"], strict=False) if s in policy and policy[s]["score"] != sc
    ]
    logged = [(sc, s) for s, sc in zip(seeds, scores["policy"], strict=False) if s in policy]
    strips = []
    for label, (score, seed) in (("best", max(logged)), ("worst", min(logged))) if logged else ():
        file = f"filmstrip_{label}.png"
        plot_filmstrip(
            policy[seed], job.out / file, f"swinplus, {label} episode: seed {seed}, score {score:.0f}"
        )
        strips.append(
            {
                "label": label,
                "seed": seed,
                "score": score,
                "decisions": len(policy[seed]["actions"]),
                "file": file,
            }
        )
    names = list(json.loads((ckpt / "config.json").read_text())["action_names"])
    fractions = {}
    plan = _baseline_plan(job)
    for agent in ("policy", "expert", "random"):
        counts = np.zeros(len(names))
        for log in logs[agent].values():
            counts += np.bincount(log["actions"].astype(np.int64), minlength=len(names))[: len(names)]
        unlogged = [s for s in plan[agent][0] if s not in logs[agent]] if agent in plan else []
        for seed in unlogged:
            # A game served from the baseline cache was not played, so left no episode log: its cache
            # entry counts the presses of the game that was.
            entry = baseline_cache.lookup(agent, seed, plan[agent][1])
            if entry is None:
                logger.warning(
                    "watch: %s seed %d has no episode log and no cache entry: left out", agent, seed
                )
                continue
            pressed = np.asarray(entry["action_counts"], dtype=float)[: len(names)]
            counts[: len(pressed)] += pressed
        if counts.sum():
            fractions["swinplus" if agent == "policy" else agent] = (counts / counts.sum()).tolist()
    plot_actions(fractions, names, job.out / "actions.png")
    videos = []
    for path in sorted((job.out / "eval" / "videos").glob("*/eval_episode_*.mp4")):
        i = int(path.stem.rsplit("_", 1)[1])
        if i < len(seeds):
            videos.append(
                {"seed": seeds[i], "score": scores["policy"][i], "file": str(path.relative_to(job.out))}
            )
    videos.sort(key=lambda v: v["seed"])
    return {
        "filmstrips": strips,
        "actions": fractions,
        "action_names": names,
        "videos": videos,
        "mismatch": ", ".join(f"seed {s}" for s in mismatch),
    }


def data_facts(job: Job, expert: dict) -> dict:
    """What the report says about the data: sizes, frozen frames, how much episodes repeat."""
    from dataset_tools.agc_overlap import max_common_prefix, repeated_screens
    from dataset_tools.agc_record import existing_ids

    held = dataset_size(job.heldout_dataset)
    repeated, _ = repeated_screens(job.heldout_demos, job.demos, GAME)
    return {
        "source": (
            f"AGC release at {job.args.agc_root}"
            if job.args.agc_root
            else f"agc-record: {job.recipe.episodes} expert episodes (seeds {job.args.record_seed}..), "
            f"frameskip 4, sticky 0.25"
        ),
        "expert_episodes": expert["episodes"],
        "expert_mean_score": expert["mean_score"],
        "expert_decisions": expert["decisions"],
        "expert_frozen": expert["frozen"],
        "expert_frames": expert["training_frames"],
        "max_common_prefix": max_common_prefix(job.demos, GAME, existing_ids(job.demos, GAME)),
        "heldout_frames": held["frames"],
        "heldout_episodes": held["episodes"],
        "heldout_seed": HELDOUT_SEED,
        "heldout_phase": HELDOUT_PHASE,
        "heldout_repeated": repeated,
    }


def _split(dataset: Path, split: float) -> tuple[list[int], list[int]]:
    """Episode lengths of `dataset` and the episodes lerobot-train holds out for `split`, from one read
    of its metadata."""
    from lerobot.datasets import LeRobotDatasetMetadata

    from .validation import heldout_episodes

    meta = LeRobotDatasetMetadata(REPO_ID, root=dataset)
    return list(meta.episodes["length"]), heldout_episodes(meta, split)


def _train_frames(dataset: Path, split: float) -> int:
    lengths, held = _split(dataset, split)
    return sum(n for e, n in enumerate(lengths) if e not in held)


def agc_facts(job: Job, split: float) -> dict:
    """The report's data section for a converted AGC release (lerobot-train's split holds out)."""
    size = dataset_size(job.dataset(0))
    lengths, held = _split(job.dataset(0), split)
    return {
        "source": f"AGC release at {job.args.agc_root}",
        "expert_episodes": size["episodes"],
        "expert_mean_score": float("nan"),
        "expert_decisions": size["frames"],
        "expert_frozen": 0,
        "expert_frames": size["frames"],
        "max_common_prefix": "not measured",
        "heldout_frames": sum(lengths[e] for e in held),
        "heldout_episodes": len(held),
        "heldout_seed": "-",
        "heldout_phase": f"lerobot-train's eval_split={split}",
        "heldout_repeated": "not measured",
    }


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
    return train_stage(job, 0, steps, init=None, eval_split=split), expert, split


def dagger_round_stage(job: Job, r: int, ckpt: Path) -> Path:
    """DAgger round r: the latest policy plays, the expert labels, the data grow, training continues."""
    from dataset_tools.agc_record import existing_ids

    played = dagger_stage(job, r, ckpt)
    ids = round_trajectories(
        existing_ids(job.demos, GAME), job.recipe.episodes, job.recipe.dagger_expert_episodes
    )
    size = convert_stage(job, job.demos, job.dataset(r), f"round{r}", ids)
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
    """Held-out accuracy of every head (`python -m lerobot_swinplus.validation`): on the episode
    recorded apart, or on lerobot-train's held-out split of an AGC release."""
    if (done := job.result("heldout")) is not None:
        return done
    t0 = time.perf_counter()
    dataset, share = (job.dataset(0), split) if job.args.agc_root else (job.heldout_dataset, 1.0)
    log, result = job.logs / "heldout.log", job.logs / "heldout.json"
    cmd = [sys.executable, "-m", "lerobot_swinplus.validation", str(ckpt), f"--dataset.root={dataset}"]
    cmd += [f"--dataset.repo_id={REPO_ID}", "--eval-split", str(share), "--output", str(result)]
    where = "lerobot-train's held-out episodes" if job.args.agc_root else "the held-out expert episode"
    with Stage(
        "held-out accuracy", f"every head of the last checkpoint on {where}", log, bar_progress
    ) as stage:
        run(cmd, log)
        heldout = json.loads(result.read_text())
        stage.done(
            f"{heldout['frames']} frames, mean of heads {heldout['mean']:.3f}, "
            f"selected ({heldout['inference_head']}) {heldout['selected']:.3f}"
        )
    job.timed("heldout", t0)
    return job.complete("heldout", heldout)


def report_stage(
    job: Job,
    ckpt: Path,
    heldout: dict,
    scores: dict[str, list[float]],
    watch: dict,
    expert: dict | None,
    split: float,
    command: str,
) -> Path:
    """`report.md` / `report.json` and the figures in the run folder; returns the report's path."""
    args, out = job.args, job.out
    round_starts = [float(sum(r["steps"] for r in job.rounds[:k])) for k in range(1, len(job.rounds))]
    if job.curves:
        plot_curves(job.curves, out / "curves.png", round_starts)
    plot_scores(
        {"swinplus": scores["policy"], "random": scores["random"], "expert": scores["expert"]},
        out / "scores.png",
    )
    seeds = [args.seed + i for i in range(args.eval_episodes)]
    info = {
        "command": command,
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores, "
        f"Python {platform.python_version()}",
        "recipe": {
            "name": args.scale,
            **asdict(job.recipe),
            "effective_batch_size": job.recipe.effective_batch_size,
        },
        "data": data_facts(job, expert) if expert else agc_facts(job, split),
        "rounds": job.rounds,
        "checkpoint": str(ckpt.relative_to(out)),
        "heldout": heldout,
        "protocol": "ALE MsPacman-v5 through `lerobot-eval --env.type=atari`: frameskip 4, sticky actions "
        "0.25, episodes to game over (or the env's max_episode_steps); "
        f"seeds {seeds[0]}..{seeds[-1]}, one per episode; random and expert agents use the same env and seeds",
        "scores": {
            "swinplus": score_stats(scores["policy"]),
            "random": score_stats(scores["random"]),
            "expert": score_stats(scores["expert"]),
        },
        "beats_random": sum(p > q for p, q in zip(scores["policy"], scores["random"], strict=False)),
        "per_episode": {"seeds": seeds, **scores},
        "watch": watch,
        "timings": job.timings,
        "curves": job.curves,
    }
    return write_report(out, info)


def score_table(report: str) -> str:
    """The report's game-score table and the line under it, for the console."""
    lines = report.split("\n")
    i = lines.index("| agent | episodes | mean | std | min | max |")
    end = next(k for k in range(i, len(lines)) if lines[k].startswith("swinplus beats"))
    return "\n".join(lines[i : end + 1])
