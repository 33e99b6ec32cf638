"""The main job: expert demonstrations -> LeRobot dataset -> lerobot-train -> DAgger rounds ->
lerobot-eval -> report.

    swinplus-pipeline --output runs/main                  # default recipe, ~25 min on 2 CPU cores
    swinplus-pipeline --output runs/long --scale long     # the longer budget, ~2 h
    swinplus-pipeline --output runs/paper --scale paper   # Table 3: one frame, 9,216 frames, 100 epochs
    swinplus-pipeline --output runs/agc --agc-root AGC    # the real AGC release instead of recording

Stages, each a real console script with its log in `<output>/logs/`:

1. record: `agc-record` plays the expert (with exploration noise) for the training episodes, and one
   more episode, apart, for the held-out accuracy;
2. convert: `agc-to-lerobot`, frozen-board decisions dropped;
3. train: `lerobot-train --policy.type=swinplus` (behaviour cloning, round 0);
4. DAgger rounds (`--dagger-rounds N`): `agc-record --policy <latest checkpoint> --beta B` appends
   episodes the policy plays, labelled by the expert; the whole root is converted again and training
   continues from the latest checkpoint (`lerobot-train --policy.path`);
5. held-out accuracy of every head on the held-out episode;
6. play: `lerobot-eval --env.type=atari` on seeds 1000.. and, on the other core meanwhile, the random
   agent and the expert on the same seeds;
7. report: `<output>/report.md` (+ `report.json`, `curves.png`, `scores.png`).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import platform
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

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
    run,
    score_stats,
    start,
    train_command,
)

logger = logging.getLogger("swinplus-pipeline")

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


@dataclass(frozen=True)
class Recipe:
    """How a run is made: demonstrations, exploration, the policy, the training budget, DAgger."""

    description: str
    episodes: int  # expert episodes to record for training
    epochs: float  # round 0: passes over the expert frames (unless `steps` is set)
    policy_args: tuple[str, ...] = ()
    noise: float = 0.0  # probability of a random press while recording (labels stay the expert's)
    batch_size: int = 16
    record_max_steps: int | None = None  # cap on decisions per recorded episode (None: to game over)
    dagger_rounds: int = 0
    dagger_episodes: int = 8  # episodes recorded per round
    dagger_beta: float = 0.0  # probability that the expert presses in a DAgger episode
    dagger_steps: int = 1000  # training steps per round
    # Expert episodes kept beside all DAgger episodes in a round's dataset, evenly spaced over the
    # recorded ones; None keeps them all (DAgger's plain aggregation, where a short round sees each
    # new frame a fraction of a time).
    dagger_expert_episodes: int | None = None
    workers: int = 2  # recording processes
    noop_max: int | None = None  # agc-record's longest no-op start (None: its default)
    keep_frozen: bool = False  # label frozen boards with the held press instead of NOOP (an ablation)
    steps: int | None = None  # round-0 training steps; fixes the budget whatever the frames recorded

    def __post_init__(self) -> None:
        for name in ("episodes", "batch_size", "workers", "dagger_episodes", "dagger_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"`{name}` must be >= 1, got {getattr(self, name)}")
        if self.epochs <= 0:
            raise ValueError(f"`epochs` must be > 0, got {self.epochs}")
        if self.dagger_expert_episodes is not None and not 1 <= self.dagger_expert_episodes <= self.episodes:
            raise ValueError(
                f"`dagger_expert_episodes` must be in [1, episodes={self.episodes}], got "
                f"{self.dagger_expert_episodes}"
            )
        if self.steps is not None and self.steps < 1:
            raise ValueError(f"`steps` must be >= 1, got {self.steps}")
        if self.dagger_rounds < 0:
            raise ValueError(f"`dagger_rounds` must be >= 0, got {self.dagger_rounds}")
        if not (0.0 <= self.noise <= 1.0 and 0.0 <= self.dagger_beta <= 1.0):
            raise ValueError(f"noise and dagger_beta must be in [0, 1], got {self.noise}, {self.dagger_beta}")


# The measured recipe (docs/quality.md): no per-token LayerNorm, two frames, cosine learning rate,
# dropout 0.1 instead of Table 3's 0.5 (which leaves the model underfitted within the budget).
PLAYING_POLICY = (
    "--policy.token_norm=none",
    "--policy.n_obs_steps=2",
    "--policy.scheduler=cosine",
    "--policy.dropout=0.1",
)

SCALES = {
    "default": Recipe(
        "the best recipe measured for a 25-minute budget on 2 CPU cores (docs/quality.md)",
        episodes=32,
        epochs=1.0,
        steps=2300,  # ~0.7 epoch of the ~50,000 frames; 10 min at ~3.9 steps/s
        policy_args=PLAYING_POLICY,
        noise=0.1,
        dagger_rounds=1,
        dagger_episodes=8,
        dagger_steps=900,
    ),
    "long": Recipe(
        "the same recipe with a 2-hour budget: more demonstrations, epochs and DAgger rounds",
        episodes=48,
        epochs=2.0,
        policy_args=PLAYING_POLICY,
        noise=0.1,
        dagger_rounds=3,
        dagger_episodes=16,
    ),
    # Table 3 / section 4.1: one frame, 9,216 frames (8 episodes cut at 1,152 decisions), 100 epochs.
    "paper": Recipe(
        "the paper's Table 3 configuration and data size (one frame, LayerNorm, no DAgger)",
        episodes=8,
        epochs=100.0,
        record_max_steps=1152,
    ),
    # For the tests: seconds, not minutes (the intro takes ~60 frozen decisions).
    "tiny": Recipe(
        "a miniature of the default recipe for the tests",
        episodes=2,
        epochs=1.0,
        policy_args=PLAYING_POLICY,
        noise=0.1,
        batch_size=8,
        record_max_steps=100,
        dagger_rounds=1,
        dagger_episodes=1,
        dagger_steps=3,
        workers=1,
    ),
}


@dataclass
class Job:
    """The run folder and what the stages leave there."""

    out: Path
    recipe: Recipe
    args: argparse.Namespace
    timings: dict[str, float] = field(default_factory=dict)
    rounds: list[dict] = field(default_factory=list)
    curves: list[dict] = field(default_factory=list)

    @property
    def logs(self) -> Path:
        return self.out / "logs"

    @property
    def demos(self) -> Path:
        return Path(self.args.agc_root) if self.args.agc_root else self.out / "demos"

    @property
    def heldout_demos(self) -> Path:
        return self.out / "heldout"

    @property
    def heldout_dataset(self) -> Path:
        return self.out / "heldout_dataset"

    def dataset(self, r: int) -> Path:
        return self.out / "data" / f"round{r}"

    def train_dir(self, r: int) -> Path:
        return self.out / "train" / f"round{r}"

    def timed(self, name: str, t0: float) -> None:
        self.timings[f"{name}_s"] = self.timings.get(f"{name}_s", 0.0) + time.perf_counter() - t0


def record_command(root: Path, episodes: int, seed: int, recipe: Recipe, *extra: str) -> list[str]:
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
        "--no-progress",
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
    t0 = time.perf_counter()
    rec = job.recipe
    phases = ["--noop-phases", ",".join(map(str, TRAIN_PHASES))]
    train = start(
        record_command(
            job.demos, rec.episodes, job.args.record_seed, rec, "--noise", str(rec.noise), *phases
        ),
        job.logs / "record.log",
        threads=1,
    )
    # The held-out episode is always plain expert play in its own phase, whatever the ablation.
    held_recipe = replace(rec, workers=1, noop_max=None, keep_frozen=False)
    held_log = job.logs / "record_heldout.log"
    held = start(
        record_command(job.heldout_demos, 1, HELDOUT_SEED, held_recipe, "--noop-phases", str(HELDOUT_PHASE)),
        held_log,
        threads=1,
    )
    summary = read_record_summary(finish(train, job.logs / "record.log"))
    read_record_summary(finish(held, held_log))
    job.timed("record", t0)
    return summary


def convert_stage(
    job: Job, root: Path, dataset: Path, name: str, trajectories: list[int] | None = None
) -> dict:
    t0 = time.perf_counter()
    fps = None if job.args.agc_root and root == job.demos else 15  # one row per 4-frame decision
    run(convert_command(root, dataset, fps, trajectories), job.logs / f"convert_{name}.log")
    job.timed("convert", t0)
    return dataset_size(dataset)


def train_stage(job: Job, r: int, steps: int, init: Path | None, eval_split: float = 0.0) -> Path:
    """Round r of training: a new policy (r = 0) or continued from `init`; returns its checkpoint.
    `eval_split` holds out lerobot-train's share of episodes (for an AGC release)."""
    t0 = time.perf_counter()
    log_freq = max(1, steps // 25)
    text = run(
        train_command(
            job.dataset(r),
            job.train_dir(r),
            steps,
            job.recipe.batch_size,
            job.args.train_seed + r,
            log_freq,
            job.recipe.policy_args,
            init=init,
            eval_split=eval_split,
        ),
        job.logs / f"train_round{r}.log",
    )
    first = int(job.curves[-1]["step"]) if job.curves else 0
    job.curves += parse_train_log(text, log_freq, first_step=first)
    job.timed("train", t0)
    job.rounds[-1]["train_s"] = time.perf_counter() - t0
    return checkpoint_of(job.train_dir(r))


def dagger_stage(job: Job, r: int, ckpt: Path) -> dict:
    """Record round r: the checkpoint plays (the expert with probability beta), the expert labels."""
    t0 = time.perf_counter()
    rec = job.recipe
    cmd = record_command(job.demos, rec.dagger_episodes, DAGGER_SEED + 100 * r, rec)
    cmd += [
        "--policy",
        str(ckpt),
        "--beta",
        str(rec.dagger_beta),
        "--noop-phases",
        ",".join(map(str, TRAIN_PHASES)),
    ]
    summary = read_record_summary(run(cmd, job.logs / f"dagger_round{r}.log", threads=1))
    job.timed("dagger_record", t0)
    return summary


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


def steps_for(frames: int, epochs: float, batch_size: int) -> int:
    return max(1, math.ceil(epochs * frames / batch_size))


def evaluate_stage(job: Job, ckpt: Path) -> dict[str, list[float]]:
    """lerobot-eval on the evaluation seeds; the random agent and the expert meanwhile, same seeds."""
    t0 = time.perf_counter()
    args = job.args
    eval_dir = job.out / "eval"
    proc = start(
        eval_command(
            ckpt, eval_dir, args.eval_episodes, args.seed, args.max_episode_steps, args.eval_batch_size
        ),
        job.logs / "eval.log",
        threads=1,  # the baselines use the other core
    )
    seeds = [args.seed + i for i in range(args.eval_episodes)]
    env_kwargs = {"max_episode_steps": args.max_episode_steps} if args.max_episode_steps else {}
    random_scores = baseline_scores("random", seeds, env_kwargs, progress=False)
    expert_seeds = seeds[: args.expert_episodes] if args.expert_episodes else seeds
    expert_scores = baseline_scores("expert", expert_seeds, env_kwargs, progress=False)
    finish(proc, job.logs / "eval.log")
    job.timed("eval", t0)
    return {"policy": eval_scores(eval_dir), "random": random_scores, "expert": expert_scores}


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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swinplus-pipeline", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--output", type=Path, default=Path("runs/main"), help="run folder (refused if not empty)")
    p.add_argument("--scale", choices=sorted(SCALES), default="default", help="the recipe (default: default)")
    p.add_argument(
        "--agc-root", type=Path, help="convert this AGC release instead of recording demonstrations"
    )
    p.add_argument("--episodes", type=int, help="expert episodes to record (overrides the scale)")
    p.add_argument("--epochs", type=float, help="round-0 training epochs (overrides the scale's steps)")
    p.add_argument("--steps", type=int, help="round-0 training steps (overrides epochs)")
    p.add_argument("--dagger-rounds", type=int, help="DAgger rounds after round 0 (overrides the scale)")
    p.add_argument("--dagger-episodes", type=int, help="episodes recorded per DAgger round")
    p.add_argument("--dagger-steps", type=int, help="training steps per DAgger round (overrides the scale)")
    p.add_argument(
        "--dagger-expert-episodes",
        type=int,
        help="expert episodes kept beside the DAgger episodes in a round's data (default: the scale's)",
    )
    p.add_argument("--eval-episodes", type=int, default=30)
    p.add_argument("--eval-batch-size", type=int, default=30, help="lerobot-eval's --eval.batch_size")
    p.add_argument("--expert-episodes", type=int, help="expert baseline episodes (default: all eval seeds)")
    p.add_argument(
        "--max-episode-steps", type=int, help="cap on env steps per eval episode (default: full game)"
    )
    p.add_argument("--seed", type=int, default=1000, help="first evaluation seed (lerobot-eval's --seed)")
    p.add_argument("--record-seed", type=int, default=0)
    p.add_argument("--train-seed", type=int, default=1000)
    p.add_argument("--noise", type=float, help="exploration noise while recording (overrides the scale)")
    p.add_argument("--noop-max", type=int, help="agc-record's longest no-op start (0: no diverse starts)")
    p.add_argument(
        "--keep-frozen", action="store_true", help="label frozen boards with the held press (an ablation)"
    )
    p.add_argument("--overwrite", action="store_true")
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
    return args


def recipe_from(args: argparse.Namespace) -> Recipe:
    recipe = SCALES[args.scale]
    overrides = {
        "episodes": args.episodes,
        "epochs": args.epochs,
        "steps": args.steps,
        "dagger_rounds": args.dagger_rounds,
        "dagger_episodes": args.dagger_episodes,
        "dagger_steps": args.dagger_steps,
        "dagger_expert_episodes": args.dagger_expert_episodes,
        "noise": args.noise,
        "noop_max": args.noop_max,
        "keep_frozen": args.keep_frozen or None,
    }
    recipe = replace(recipe, **{k: v for k, v in overrides.items() if v is not None})
    if args.epochs is not None and args.steps is None:
        recipe = replace(recipe, steps=None)  # an explicit --epochs beats the scale's fixed steps
    return replace(recipe, policy_args=merge_policy_args(recipe.policy_args, args.policy_args))


def merge_policy_args(base: tuple[str, ...], extra: tuple[str, ...]) -> tuple[str, ...]:
    """`base` with each `--policy.FIELD=` of `extra` replacing the same field's flag."""
    merged = {a.split("=", 1)[0]: a for a in base}
    merged.update({a.split("=", 1)[0]: a for a in extra})
    return tuple(merged.values())


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S", force=True)
    try:
        recipe = recipe_from(args)
    except ValueError as e:
        raise SystemExit(f"swinplus-pipeline: error: {e}") from None
    if args.agc_root and args.dagger_rounds:
        raise SystemExit(
            "swinplus-pipeline: error: --dagger-rounds needs recorded demonstrations, not --agc-root"
        )
    if args.agc_root:
        recipe = replace(recipe, dagger_rounds=0)
    out: Path = args.output.resolve()
    if out.exists() and any(out.iterdir()):
        if not args.overwrite:
            raise SystemExit(f"error: {out} is not empty (pass --overwrite to replace it)")
        shutil.rmtree(out)
    job = Job(out, recipe, args)
    job.logs.mkdir(parents=True)
    t_start = time.perf_counter()

    # 1-3. Expert demonstrations (or a real AGC release), converted, behaviour cloning.
    if args.agc_root:
        size = convert_stage(job, job.demos, job.dataset(0), "round0")
        expert = None
    else:
        expert = record_stage(job)
        convert_stage(job, job.heldout_demos, job.heldout_dataset, "heldout")
        size = convert_stage(job, job.demos, job.dataset(0), "round0")
    split = AGC_EVAL_SPLIT if args.agc_root else 0.0
    train_frames = size["frames"] if not split else _train_frames(job.dataset(0), split)
    steps = recipe.steps or steps_for(train_frames, recipe.epochs, recipe.batch_size)
    job.rounds.append({"round": 0, "frames": train_frames, "new_frames": train_frames, "steps": steps})
    ckpt = train_stage(job, 0, steps, init=None, eval_split=split)

    # 4. DAgger: the latest policy plays, the expert labels, the data grow, training continues.
    from dataset_tools.agc_record import existing_ids

    for r in range(1, recipe.dagger_rounds + 1):
        played = dagger_stage(job, r, ckpt)
        ids = round_trajectories(
            existing_ids(job.demos, GAME), recipe.episodes, recipe.dagger_expert_episodes
        )
        size = convert_stage(job, job.demos, job.dataset(r), f"round{r}", ids)
        new = played["training_frames"]
        steps = recipe.dagger_steps
        job.rounds.append({"round": r, "frames": size["frames"], "new_frames": new, "steps": steps})
        job.rounds[-1]["played"] = played
        ckpt = train_stage(job, r, steps, init=ckpt)

    # 5. Held-out accuracy of every head.
    t0 = time.perf_counter()
    from .validation import head_accuracies

    if args.agc_root:
        heldout = head_accuracies(ckpt, REPO_ID, job.dataset(0), _split(job.dataset(0), split)[1])
    else:
        episodes = list(range(dataset_size(job.heldout_dataset)["episodes"]))
        heldout = head_accuracies(ckpt, REPO_ID, job.heldout_dataset, episodes)
    job.timed("heldout", t0)

    # 6. Play.
    scores = evaluate_stage(job, ckpt)
    job.timings["total_s"] = time.perf_counter() - t_start

    # 7. Report.
    round_starts = [float(sum(r["steps"] for r in job.rounds[:k])) for k in range(1, len(job.rounds))]
    if job.curves:
        plot_curves(job.curves, out / "curves.png", round_starts)
    plot_scores(
        {"swinplus": scores["policy"], "random": scores["random"], "expert": scores["expert"]},
        out / "scores.png",
    )
    seeds = [args.seed + i for i in range(args.eval_episodes)]
    info = {
        "command": " ".join(["swinplus-pipeline", *(argv if argv is not None else sys.argv[1:])]),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores, "
        f"Python {platform.python_version()}",
        "recipe": {"name": args.scale, **asdict(recipe)},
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
        "timings": job.timings,
        "curves": job.curves,
    }
    path = write_report(out, info)
    print(path.read_text())
    logger.info("report: %s (%.1f min)", path, job.timings["total_s"] / 60)


if __name__ == "__main__":
    main()
