"""The main job's last stage: the facts the report states about the data, the figures, and
`report.md` / `report.json` in the run folder (written by `jobs/report.py`)."""

from __future__ import annotations

import os
import platform
from dataclasses import asdict
from pathlib import Path

from dataset_tools.agc_layout import existing_ids
from dataset_tools.agc_overlap import max_common_prefix, repeated_screens

from ..commands import dataset_size, score_stats, screens
from ..games import GAMES
from ..report import ANCHORS, plot_curves, plot_scores, write_report
from ..run_folder import Job
from .record_stages import HELDOUT_PHASE, HELDOUT_SEED
from .train_stages import split_episodes


def data_facts(job: Job, expert: dict) -> dict:
    """What the report says about the data: sizes, frozen frames, how much episodes repeat."""
    held = dataset_size(job.heldout_dataset)
    repeated, _ = repeated_screens(job.heldout_demos, job.demos, job.game)
    return {
        "source": (
            f"AGC release at {job.args.agc_root}"
            if job.args.agc_root
            else f"agc-record: {job.recipe.episodes} expert episodes (seeds {job.args.record_seed}..), "
            f"frameskip 4, sticky 0.25, {screens(job.max_pool_frames)}"
        ),
        "expert_episodes": expert["episodes"],
        "expert_mean_score": expert["mean_score"],
        "expert_decisions": expert["decisions"],
        "expert_frozen": expert["frozen"],
        "expert_frames": expert["training_frames"],
        "max_common_prefix": max_common_prefix(job.demos, job.game, existing_ids(job.demos, job.game)),
        "heldout_frames": held["frames"],
        "heldout_episodes": held["episodes"],
        "heldout_seed": HELDOUT_SEED,
        "heldout_phase": HELDOUT_PHASE,
        "heldout_repeated": repeated,
    }


def agc_facts(job: Job, split: float) -> dict:
    """The report's data section for a converted AGC release (lerobot-train's split holds out)."""
    size = dataset_size(job.dataset(0))
    lengths, held = split_episodes(job.dataset(0), split)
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


def report_stage(
    job: Job,
    ckpt: Path,
    heldout: dict,
    onpolicy: dict | None,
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
    facts = GAMES[job.game]
    plot_scores(
        {"swinplus": scores["policy"], "random": scores["random"], "expert": scores["expert"]},
        out / "scores.png",
        facts.title,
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
        "onpolicy": onpolicy,
        "protocol": f"ALE {facts.task} through `lerobot-eval --env.type=atari`: frameskip 4, sticky actions "
        f"0.25, {screens(job.max_pool_frames)}, {_episode_end(args.max_episode_steps)}; "
        f"seeds {seeds[0]}..{seeds[-1]}, one per episode; random and expert agents use the same env and seeds"
        + _expert_cut(job, len(scores["expert"])),
        "anchors": ANCHORS if job.game == "mspacman" else facts.anchors.line(facts.title),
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


def _episode_end(cap: int | None) -> str:
    if cap is None:
        return "episodes to game over"
    return f"episodes to game over or {cap} decisions, whichever comes first (the policy's and the random agent's)"


def _expert_cut(job: Job, games: int) -> str:
    """What the protocol line adds when the expert's baseline games are cut (`GameJob.expert_max_steps`)."""
    cap = GAMES[job.game].expert_max_steps
    if cap is None:
        return ""
    return (
        f" (the expert's {games} games cut at {cap} decisions: its look-ahead takes 40-90 ms a decision and it "
        "survives long, so its score is a lower bound of a full game's)"
    )


def score_table(report: str) -> str:
    """The report's game-score table and the line under it, for the console."""
    lines = report.split("\n")
    i = lines.index("| agent | episodes | mean | std | min | max |")
    end = next(k for k in range(i, len(lines)) if lines[k].startswith("swinplus beats"))
    return "\n".join(lines[i : end + 1])
