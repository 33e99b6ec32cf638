"""The main job: demonstrations -> AGC layout -> LeRobot dataset -> lerobot-train -> lerobot-eval -> report.

Every stage runs the project's real command-line entry points (`agc-record`, `agc-to-lerobot`,
`lerobot-train`, `lerobot-eval`) as subprocesses, so the job exercises exactly what a user runs.

    swinplus-pipeline --output runs/main                  # default size, ~20 min on 2 CPU cores
    swinplus-pipeline --output runs/paper --scale paper   # the paper's 9,216 frames x 100 epochs
    swinplus-pipeline --output runs/agc --agc-root AGC    # the real AGC release instead of recording

The report (`<output>/report.md`, with `curves.png` and `scores.png`) holds the training curves,
the held-out accuracy of every head and a score table of the trained policy, a random agent and
the expert, all played with the same protocol and the same per-episode seeds.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .expert import play_expert_episode, play_random_episode

logger = logging.getLogger("swinplus-pipeline")

REPO_ID = "local/mspacman"
EVAL_SPLIT = 0.1


@dataclass
class Scale:
    """How big a run is: demonstrations to record (or frames to take) and the training budget."""

    episodes: int  # expert episodes to record
    epochs: float
    batch_size: int = 16
    record_max_steps: int | None = None  # cap on decisions per recorded episode (None: to game over)


SCALES = {
    # Sized to finish within 20 minutes on a 2-core CPU (see docs/main_job.md for the timing).
    "default": Scale(episodes=4, epochs=3.0),
    # Table 3 / section 4.1: 9,216 frames (8 episodes cut at 1,152 decisions; 90 % train), 100 epochs,
    # batch 16.
    "paper": Scale(episodes=8, epochs=100.0, record_max_steps=1152),
    # For the tests: seconds, not minutes.
    "tiny": Scale(episodes=2, epochs=1.0, batch_size=8, record_max_steps=40),
}


def bin_path(name: str) -> str:
    """A console script of this environment (next to the running interpreter), else from PATH."""
    local = Path(sys.executable).parent / name
    return str(local) if local.exists() else name


def stage_env(threads: int | None = None) -> dict[str, str]:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    if threads:
        env["OMP_NUM_THREADS"] = env["MKL_NUM_THREADS"] = str(threads)
    return env


def start(cmd: list[str], log_file: Path, threads: int | None = None) -> subprocess.Popen:
    """Start a stage in the background, its output going to `log_file`."""
    logger.info("$ %s", " ".join(cmd))
    with open(log_file, "w") as f:
        return subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, text=True, env=stage_env(threads))


def finish(proc: subprocess.Popen, log_file: Path) -> str:
    """Wait for a stage; fail with the tail of its log on error."""
    code = proc.wait()
    text = log_file.read_text()
    if code != 0:
        raise SystemExit(f"stage failed ({code}): {' '.join(proc.args)}\n--- {log_file} ---\n{text[-4000:]}")
    return text


def run(cmd: list[str], log_file: Path, threads: int | None = None) -> str:
    return finish(start(cmd, log_file, threads), log_file)


def train_command(
    dataset: Path,
    repo_id: str,
    out: Path,
    steps: int,
    batch_size: int,
    seed: int,
    log_freq: int,
    *policy_args: str,
) -> list[str]:
    """`lerobot-train --policy.type=swinplus` with the project's split (`EVAL_SPLIT` of episodes
    held out), one loader worker and one checkpoint at the end."""
    return [
        bin_path("lerobot-train"),
        "--policy.type=swinplus",
        *policy_args,
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={dataset}",
        f"--dataset.eval_split={EVAL_SPLIT}",
        "--policy.device=cpu",
        f"--output_dir={out}",
        f"--steps={steps}",
        f"--batch_size={batch_size}",
        "--num_workers=1",
        f"--log_freq={log_freq}",
        f"--save_freq={steps}",
        f"--seed={seed}",
    ]


def eval_command(
    ckpt: Path, eval_dir: Path, episodes: int, seed: int, max_episode_steps: int | None = None
) -> list[str]:
    """`lerobot-eval` with the project's game protocol: Ms. Pac-Man through `--env.type=atari`,
    one env, episode i reset with seed `seed + i`, full games unless `max_episode_steps`."""
    cap = [f"--env.max_episode_steps={max_episode_steps}"] if max_episode_steps else []
    return [
        bin_path("lerobot-eval"),
        f"--policy.path={ckpt}",
        "--env.type=atari",
        "--env.task=MsPacman-v5",
        f"--eval.n_episodes={episodes}",
        "--eval.batch_size=1",
        "--policy.device=cpu",
        f"--output_dir={eval_dir}",
        f"--seed={seed}",
        *cap,
    ]


def eval_scores(eval_dir: Path) -> list[float]:
    """Per-episode game scores of a lerobot-eval run (0.6.1: `per_task[0].metrics.sum_rewards[i]`)."""
    info = json.loads((eval_dir / "eval_info.json").read_text())
    return [float(r) for r in info["per_task"][0]["metrics"]["sum_rewards"]]


_METRIC = re.compile(r"(\w+):(-?[0-9.]+(?:e-?\d+)?)\b")


def parse_train_log(text: str, log_freq: int) -> list[dict[str, float]]:
    """The metrics of every `step:` line lerobot-train logs (loss, loss_h*, acc_h*, acc)."""
    rows = []
    for line in text.splitlines():
        if " step:" not in line or "loss_h0:" not in line:
            continue
        metrics = {k: float(v) for k, v in _METRIC.findall(line.split(" step:", 1)[1]) if k != "smpl"}
        metrics["step"] = float(log_freq * (len(rows) + 1))  # lerobot prints the step as "1K"
        rows.append(metrics)
    return rows


def plot_curves(rows: list[dict[str, float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["step"] for r in rows]
    heads = sorted({k[len("loss_h") :] for r in rows for k in r if k.startswith("loss_h")}, key=int)
    fig, (ax_l, ax_a) = plt.subplots(1, 2, figsize=(12, 4.5))
    ax_l.plot(steps, [r["loss"] for r in rows], "k-", lw=2, label="total (Eq. 6)")
    for h in heads:
        ax_l.plot(steps, [r[f"loss_h{h}"] for r in rows], lw=1, label=f"head {h}")
        ax_a.plot(steps, [r[f"acc_h{h}"] for r in rows], lw=1, label=f"head {h}")
    ax_a.plot(steps, [r["acc"] for r in rows], "k-", lw=2, label="selected head(s)")
    ax_l.set(xlabel="step", ylabel="cross-entropy", title="training loss")
    ax_a.set(xlabel="step", ylabel="accuracy", title="training accuracy (per batch window)", ylim=(0, 1))
    for ax in (ax_l, ax_a):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_scores(scores: dict[str, list[float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.boxplot(list(scores.values()), tick_labels=list(scores.keys()), showmeans=True)
    for i, vals in enumerate(scores.values(), start=1):
        ax.scatter(
            np.full(len(vals), i) + np.random.default_rng(i).uniform(-0.1, 0.1, len(vals)),
            vals,
            s=8,
            alpha=0.5,
        )
    ax.set(ylabel="game score", title="Ms. Pac-Man score per episode (same seeds)")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def score_stats(scores: list[float]) -> dict[str, float]:
    a = np.asarray(scores, dtype=float)
    return {
        "mean": float(a.mean()),
        "std": float(a.std()),
        "min": float(a.min()),
        "max": float(a.max()),
        "n": len(a),
    }


def baseline_scores(agent: str, seeds: list[int], env_kwargs: dict) -> list[float]:
    """Play `agent` ("random" or "expert") once per seed with the evaluation protocol."""
    play = play_expert_episode if agent == "expert" else play_random_episode
    return [
        float(play(seed=s, **env_kwargs)["score"]) for s in tqdm(seeds, desc=f"{agent} agent", unit="episode")
    ]


def write_report(out: Path, info: dict) -> Path:
    lines = [
        "# swinplus main job report",
        "",
        f"Command: `{info['command']}`",
        f"Machine: {info['machine']}; total time {info['timings']['total_s'] / 60:.1f} min.",
        "",
        "## Data",
        f"- source: {info['source']}",
        f"- dataset: {info['dataset']['frames']} frames in {info['dataset']['episodes']} episodes "
        f"({info['dataset']['fps']} fps), held-out split {EVAL_SPLIT} of episodes",
        f"- training: {info['train']['steps']} steps x batch {info['train']['batch_size']} "
        f"(~{info['train']['epochs']:.1f} epochs over the training frames)",
        "",
        "## Training curves",
        "",
        "![training curves](curves.png)",
        "",
        f"Last logged window: loss {info['train']['last']['loss']:.3f}, "
        f"training accuracy of the selected head(s) {info['train']['last']['acc']:.3f}.",
        "",
        "## Held-out accuracy",
        "",
        f"{info['heldout']['frames']} frames of episodes {info['heldout']['episodes']}.",
        "",
        "| head | "
        + " | ".join(info["heldout"]["heads"])
        + " | mean of heads | selected (`"
        + info["heldout"]["inference_head"]
        + "`) |",
        "|---" * (len(info["heldout"]["heads"]) + 3) + "|",
        "| accuracy | "
        + " | ".join(f"{v:.3f}" for v in info["heldout"]["heads"].values())
        + f" | {info['heldout']['mean']:.3f} | {info['heldout']['selected']:.3f} |",
        "",
        "## Game score",
        "",
        f"Protocol: {info['protocol']}.",
        "",
        "| agent | episodes | mean | std | min | max |",
        "|---|---|---|---|---|---|",
    ]
    for name, st in info["scores"].items():
        lines.append(
            f"| {name} | {st['n']} | {st['mean']:.1f} | {st['std']:.1f} | {st['min']:.0f} | {st['max']:.0f} |"
        )
    lines += [
        "",
        "![scores](scores.png)",
        "",
        "Per-episode scores (seed: policy / random / expert):",
        "",
    ]
    per = info["per_episode"]
    for i, seed in enumerate(per["seeds"]):
        row = " / ".join(
            f"{per[k][i]:.0f}" if i < len(per[k]) else "-" for k in ("policy", "random", "expert")
        )
        lines.append(f"- {seed}: {row}")
    lines += [
        "",
        "Reference: best published behaviour cloning on human AGC data 773.8 (Kanervisto et al. 2020).",
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    (out / "report.json").write_text(json.dumps(info, indent=2))
    return path


def dataset_size(root: Path) -> dict:
    info = json.loads((root / "meta" / "info.json").read_text())
    return {"frames": info["total_frames"], "episodes": info["total_episodes"], "fps": info["fps"]}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--output", type=Path, default=Path("runs/main"), help="run folder (refused if not empty)"
    )
    parser.add_argument("--scale", choices=sorted(SCALES), default="default")
    parser.add_argument(
        "--agc-root", type=Path, help="convert this AGC release instead of recording demonstrations"
    )
    parser.add_argument("--episodes", type=int, help="expert episodes to record (overrides the scale)")
    parser.add_argument("--epochs", type=float, help="training epochs (overrides the scale)")
    parser.add_argument("--steps", type=int, help="training steps (overrides epochs)")
    parser.add_argument("--eval-episodes", type=int, default=30)
    parser.add_argument(
        "--expert-episodes", type=int, help="expert baseline episodes (default: all eval seeds)"
    )
    parser.add_argument(
        "--max-episode-steps", type=int, help="cap on env steps per eval episode (default: full game)"
    )
    parser.add_argument(
        "--seed", type=int, default=1000, help="first evaluation seed (lerobot-eval's --seed)"
    )
    parser.add_argument("--record-seed", type=int, default=0)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S")

    scale = SCALES[args.scale]
    out: Path = args.output.resolve()
    if out.exists() and any(out.iterdir()):
        if not args.overwrite:
            raise SystemExit(f"error: {out} is not empty (pass --overwrite to replace it)")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    logs = out / "logs"
    logs.mkdir()
    timings: dict[str, float] = {}
    t_start = time.perf_counter()

    # 1. Demonstrations in the AGC layout.
    t = time.perf_counter()
    if args.agc_root:
        agc_root, source = args.agc_root, f"AGC release at {args.agc_root}"
        fps_args: list[str] = []
    else:
        agc_root = out / "demos"
        episodes = args.episodes or scale.episodes
        cap = ["--max-steps", str(scale.record_max_steps)] if scale.record_max_steps else []
        record_cmd = [bin_path("agc-record"), "--game", "mspacman", "--episodes", str(episodes)]
        record_cmd += ["--output", str(agc_root), "--seed", str(args.record_seed), "--no-progress", *cap]
        run(record_cmd, logs / "record.log")
        source = f"{episodes} expert episodes recorded by agc-record (seed {args.record_seed}, frameskip 4)"
        fps_args = ["--fps", "15"]  # one row per 4-frame decision
    timings["record_s"] = time.perf_counter() - t

    # 2. Convert.
    t = time.perf_counter()
    dataset = out / "dataset"
    run(
        [
            bin_path("agc-to-lerobot"),
            str(agc_root),
            "--game",
            "mspacman",
            "--output",
            str(dataset),
            "--repo-id",
            REPO_ID,
            *fps_args,
        ],
        logs / "convert.log",
    )
    size = dataset_size(dataset)
    timings["convert_s"] = time.perf_counter() - t

    # 3. Train with lerobot-train.
    t = time.perf_counter()
    train_frames = size["frames"] * (1 - EVAL_SPLIT)
    epochs = args.epochs or scale.epochs
    steps = args.steps or max(1, math.ceil(epochs * train_frames / scale.batch_size))
    log_freq = max(1, steps // 50)
    train_dir = out / "train"
    train_log = run(
        train_command(dataset, REPO_ID, train_dir, steps, scale.batch_size, 1000, log_freq),
        logs / "train.log",
    )
    curves = parse_train_log(train_log, log_freq)
    if curves:
        plot_curves(curves, out / "curves.png")
    timings["train_s"] = time.perf_counter() - t
    ckpt = train_dir / "checkpoints" / "last" / "pretrained_model"

    # 4. Held-out accuracy of every head.
    t = time.perf_counter()
    from lerobot.datasets import LeRobotDatasetMetadata

    from .validation import head_accuracies, heldout_episodes

    heldout = head_accuracies(
        ckpt, REPO_ID, dataset, heldout_episodes(LeRobotDatasetMetadata(REPO_ID, root=dataset), EVAL_SPLIT)
    )
    timings["heldout_s"] = time.perf_counter() - t

    # 5. Play the game with lerobot-eval and, on the other core meanwhile, the baselines on the
    # same seeds (lerobot-eval resets episode i with --seed + i).
    t = time.perf_counter()
    eval_dir = out / "eval"
    eval_proc = start(
        eval_command(ckpt, eval_dir, args.eval_episodes, args.seed, args.max_episode_steps),
        logs / "eval.log",
        threads=1,  # batch-1 inference gains nothing from a second thread; the baselines use that core
    )
    seeds = [args.seed + i for i in range(args.eval_episodes)]
    env_kwargs = {"max_episode_steps": args.max_episode_steps} if args.max_episode_steps else {}
    random_scores = baseline_scores("random", seeds, env_kwargs)
    expert_seeds = seeds[: args.expert_episodes] if args.expert_episodes else seeds
    expert_scores = baseline_scores("expert", expert_seeds, env_kwargs)
    timings["baselines_s"] = time.perf_counter() - t
    finish(eval_proc, logs / "eval.log")
    policy_scores = eval_scores(eval_dir)
    timings["eval_s"] = time.perf_counter() - t

    plot_scores(
        {"swinplus": policy_scores, "random": random_scores, "expert": expert_scores}, out / "scores.png"
    )
    timings["total_s"] = time.perf_counter() - t_start

    import platform

    info = {
        "command": " ".join(["swinplus-pipeline", *(argv if argv is not None else sys.argv[1:])]),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores, Python {platform.python_version()}",
        "source": source,
        "scale": {"name": args.scale, **asdict(scale)},
        "dataset": size,
        "train": {
            "steps": steps,
            "batch_size": scale.batch_size,
            "epochs": steps * scale.batch_size / train_frames,
            "last": curves[-1] if curves else {"loss": float("nan"), "acc": float("nan")},
        },
        "heldout": heldout,
        "protocol": "ALE MsPacman-v5 through `lerobot-eval --env.type=atari`: frameskip 4, sticky actions 0.25, "
        "full action set off, episodes to game over (or the env's max_episode_steps); "
        f"seeds {seeds[0]}..{seeds[-1]}, one per episode; random and expert agents use the same env and seeds",
        "scores": {
            "swinplus": score_stats(policy_scores),
            "random": score_stats(random_scores),
            "expert": score_stats(expert_scores),
        },
        "per_episode": {
            "seeds": seeds,
            "policy": policy_scores,
            "random": random_scores,
            "expert": expert_scores,
        },
        "timings": timings,
        "curves": curves,
    }
    path = write_report(out, info)
    print(path.read_text())
    logger.info("report: %s (%.1f min)", path, timings["total_s"] / 60)


if __name__ == "__main__":
    main()
