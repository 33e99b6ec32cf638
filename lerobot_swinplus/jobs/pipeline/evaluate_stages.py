"""The main job's evaluation: lerobot-eval plays the checkpoint on the evaluation seeds while the
random agent and the expert play the same seeds (or the baseline cache serves their games), then
`watch_stage` turns the episode logs into filmstrips, action histograms and the list of videos."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np

from ...game import baseline_cache, life_ends
from ...game.baseline_cache import quiet_emulator
from ...game.episode_log import read_episode_logs
from ..commands import baseline_scores, eval_command, eval_scores, finish, score_stats, start
from ..console import Games, Stage, games_progress
from ..games import GAMES
from ..report import plot_actions, plot_filmstrip
from ..run_folder import Job

logger = logging.getLogger("swinplus")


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
    """Each baseline agent's seeds (the evaluation's; the expert's maybe the first `--expert-episodes`,
    else the game's default) and game settings (the game, the evaluation's cap on env steps if any, and
    for the expert the game's own cap, `games.GameJob.expert_max_steps`, whichever is lower)."""
    args, facts = job.args, GAMES[job.game]
    seeds = [args.seed + i for i in range(args.eval_episodes)]
    expert_episodes = args.expert_episodes or facts.expert_episodes
    return {
        "random": (seeds, facts.baseline_settings("random", args.max_episode_steps)),
        "expert": (
            seeds[:expert_episodes] if expert_episodes else seeds,
            facts.baseline_settings("expert", args.max_episode_steps),
        ),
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
            max_pool_frames=job.max_pool_frames,
            task=GAMES[job.game].task,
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
        "life_ends": life_ends.summarise(policy, job.game),
    }
