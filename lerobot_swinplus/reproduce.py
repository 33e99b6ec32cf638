"""Table 4 of the paper on our data: every backbone, the same split, budget, seeds and game protocol.

    swinplus-table4 --dataset.root runs/main/data/round0 --output runs/table4 --docs docs

For each backbone (`swinplus`, `swin`, `vit`, `dt`) and each training seed it runs
`lerobot-train --policy.type=swinplus --policy.backbone=B --seed=S` on the same dataset and
held-out split, with the main job's playing policy flags (`--policy-recipe playing`, the default:
two frames, dropout 0.1, cosine schedule, no per-token LayerNorm where the backbone has that switch)
or the paper's Table 3 configuration (`--policy-recipe paper`: one frame, LayerNorm, dropout 0.5).
It measures the held-out accuracy of the selected head(s) (`python -m lerobot_swinplus.validation`),
plays `lerobot-eval --env.type=atari` on the same game seeds, and writes a model card with those
figures into the checkpoint (a hub-format folder).
A random agent (and the expert, unless a main-job report on the same seeds is given) gives the
reference rows on the same game seeds: served from the baseline cache where it holds those games
(`baseline_cache`: the same scores, keyed on everything they depend on), else played. `--jobs`
runs (backbone, seed) pairs side by side, one CPU thread each. Each finished cell is kept as `<backbone>/seed<S>/cell.json`: `--resume`
continues an interrupted run from the cells it completed (a 12-cell table takes hours here).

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
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .pipeline_job import changed_flags, flag_values, write_json_atomic
from .recipes import SCALES, playing_policy_args
from .report import plot_scores
from .stages import (
    BASELINE_WORKERS,
    REPO_ID,
    baseline_scores,
    bin_path,
    eval_command,
    eval_scores,
    parse_train_log,
    run,
    score_stats,
    train_command,
)
from .table4_claims import comparisons, summarise

logger = logging.getLogger("swinplus-table4")

# lerobot-train's `--dataset.eval_split`: the last 10 % of the episodes are held out.
EVAL_SPLIT = 0.1
POLICY_RECIPES = ("playing", "paper")
GAME_SEED_MODES = ("spread", "same")
CELL_FILE = "cell.json"
STATE_FILE = "table4.json"
# Flags that do not change a cell's figures (a resumed run may change them).
NOT_COMPARED = ("output", "overwrite", "resume", "jobs", "docs", "render_only")

BACKBONES = ("swinplus", "swin", "vit", "dt")
# Minutes one cell took (train + eval, one thread, two cells side by side on the 2-core machine), mean
# of the three seeds in the 2026-12 re-run's cell.json files: the longest cells start first, so the
# last one does not run alone at the end (seed-major order left DT alone for its last ~20 minutes).
CELL_MINUTES = {"swinplus": 17.7, "swin": 17.0, "vit": 26.6, "dt": 32.3}
LABELS = {
    "swinplus": "Preprocessor + Swin Transformer+ + Action model (proposed)",
    "swin": "Preprocessor + Swin Transformer + Action model",
    "vit": "Preprocessor + Vision Transformer + Action model",
    "dt": "Preprocessor + Decision Transformer + Action model",
}
# Table 4 of the paper: accuracy (%), best evaluation score, average evaluation score.
PAPER = {
    "swinplus": (86.4, 1700, 286),
    "swin": (98.0, 780, 60),
    "vit": (95.1, 500, 227),
    "dt": (23.6, 680, 251),
}


def policy_args(recipe: str, backbone: str) -> tuple[str, ...]:
    """The `--policy.*` flags of a cell: the playing recipe's that `backbone` accepts, or none beyond
    the backbone (the config's defaults are Table 3's)."""
    if recipe not in POLICY_RECIPES:
        raise ValueError(f"`policy_recipe` must be one of {POLICY_RECIPES}, got {recipe!r}")
    extra = playing_policy_args(backbone) if recipe == "playing" else ()
    return (f"--policy.backbone={backbone}", *extra)


def job_order(backbones: list[str], seeds: list[int]) -> list[tuple[str, int]]:
    """(backbone, seed) cells, longest first (CELL_MINUTES), seeds in the given order within a backbone."""
    return sorted(((b, s) for s in seeds for b in backbones), key=lambda job: -CELL_MINUTES[job[0]])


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


def train_one(args: argparse.Namespace, backbone: str, seed: int, steps: int, game_seeds: list[int]) -> dict:
    """Train, measure held-out accuracy, play the game, write the model card: one Table 4 cell.

    With `--resume`, a cell whose `cell.json` exists is read back instead; any other leftover of the
    cell (an interrupted run's partial training) is removed first."""
    run_dir = args.output / backbone / f"seed{seed}"
    if args.resume and (run_dir / CELL_FILE).is_file():
        logger.info("%s seed %d: kept from the interrupted run", backbone, seed)
        return json.loads((run_dir / CELL_FILE).read_text())
    shutil.rmtree(run_dir, ignore_errors=True)
    logs = run_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    log_freq = max(1, steps // 40)
    flags = policy_args(args.policy_recipe, backbone)
    t0 = time.perf_counter()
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
        ),
        logs / "train.log",
        threads=1,
    )
    train_s = time.perf_counter() - t0
    ckpt = run_dir / "train" / "checkpoints" / "last" / "pretrained_model"
    heldout_file = run_dir / "heldout.json"
    run(
        [
            sys.executable,
            "-m",
            "lerobot_swinplus.validation",
            str(ckpt),
            "--dataset.root",
            str(args.dataset_root),
        ]
        + ["--dataset.repo_id", args.repo_id, "--eval-split", str(EVAL_SPLIT), "--output", str(heldout_file)],
        logs / "heldout.log",
        threads=1,
    )
    heldout = json.loads(heldout_file.read_text())
    eval_dir = run_dir / "eval"
    run(
        eval_command(ckpt, eval_dir, len(game_seeds), game_seeds[0], args.max_episode_steps),
        logs / "eval.log",
        threads=1,
    )
    scores = eval_scores(eval_dir)

    from .model_card import write_model_card

    stats = score_stats(scores)
    write_model_card(
        ckpt,
        args.repo_id,
        {
            "mean_score": stats["mean"],
            "best_score": stats["max"],
            "score_std": round(stats["std"], 1),
            "episodes": len(scores),
            "heldout_accuracy": round(heldout["selected"], 4),
            "steps": steps,
            "seed": seed,
            "protocol": f"lerobot-eval --env.type=atari, sticky 0.25, seeds {game_seeds[0]}..{game_seeds[-1]}",
        },
    )
    logger.info(
        "%s seed %d: held-out %.3f, mean score %.1f", backbone, seed, heldout["selected"], stats["mean"]
    )
    cell = {
        "backbone": backbone,
        "seed": seed,
        "policy_args": list(flags),
        "game_seeds": game_seeds,
        "checkpoint": str(ckpt.relative_to(args.output)),
        "heldout": heldout["selected"],
        "heldout_heads": heldout["heads"],
        "scores": scores,
        "curves": parse_train_log(text, log_freq),
        "train_s": train_s,
        "total_s": time.perf_counter() - t0,
    }
    write_json_atomic(run_dir / CELL_FILE, cell)
    return cell


def repeat_fraction(root: Path, episodes: list[int]) -> float:
    """How often the expert's action equals its previous one inside `episodes` (a copy-the-last-
    action predictor's accuracy, which bounds what a context of past actions gives for free)."""
    import pandas as pd

    files = sorted((root / "data").rglob("*.parquet"))
    df = pd.concat([pd.read_parquet(f, columns=["action", "episode_index"]) for f in files])
    df = df[df["episode_index"].isin(episodes)]
    a = np.array([np.ravel(x)[0] for x in df["action"]])
    e = df["episode_index"].to_numpy()
    same_ep = e[1:] == e[:-1]
    return float(((a[1:] == a[:-1]) & same_ep).sum() / max(same_ep.sum(), 1))


def plot_learning_curves(cells: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_l, ax_a) = plt.subplots(1, 2, figsize=(12, 4.5))
    for i, backbone in enumerate(BACKBONES):
        for cell in (c for c in cells if c["backbone"] == backbone):
            steps = [r["step"] for r in cell["curves"]]
            label = backbone if cell["seed"] == min(c["seed"] for c in cells) else None
            ax_l.plot(steps, [r["loss"] for r in cell["curves"]], color=f"C{i}", lw=1, label=label)
            ax_a.plot(steps, [r["acc"] for r in cell["curves"]], color=f"C{i}", lw=1, label=label)
    ax_l.set(xlabel="step", ylabel="Eq. 6 loss", title="training loss (one line per seed)")
    ax_a.set(xlabel="step", ylabel="accuracy", title="training accuracy, selected head(s)", ylim=(0, 1))
    for ax in (ax_l, ax_a):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_results(path: Path, plots: str, info: dict) -> None:
    s = info["summary"]
    ref = info["reference"]
    lines = [
        "# Table 4 on our data: Swin+ against Swin, ViT and Decision Transformer",
        "",
        "Produced by the committed script:",
        "",
        f"    {info['command']}",
        "",
        f"Machine: {info['machine']}. Wall time {info['wall_s'] / 60:.0f} min.",
        "",
        f"- Data: {info['dataset']} ({info['frames']} frames, {info['episodes']} episodes); lerobot-train's "
        f"`--dataset.eval_split={EVAL_SPLIT}` holds out episode(s) {info['heldout_episodes']}, "
        "on which accuracy is measured.",
        f"- Budget, the same for every backbone: {info['steps']} steps x batch {info['batch_size']} "
        f"(~{info['epochs']:.1f} epochs of the training frames{_budget_note(info)}), training seeds "
        f"{info['seeds']}. The paper "
        "trains 100 epochs; on this CPU that is about 6.7 h per run (docs/performance.md), so this table "
        "compares the backbones early in training, not converged.",
        f"- Policy: {_policy_line(info)}.",
        "- Not the main job's protocol: here lerobot-train holds the held-out episodes out of the "
        "training set (the main job trains on every recorded episode and measures accuracy on episodes "
        f"recorded apart), the training seeds are {info['seeds']} (the main job's is 1000), and each "
        f"checkpoint plays {info['episodes_per_ckpt']} games (the main job's plays 30), so the swinplus "
        "row is not the main job's report figure.",
        f"- Game: {info['protocol']}; {info['episodes_per_ckpt']} episodes per checkpoint, so "
        f"{info['episodes_per_ckpt'] * len(info['seeds'])} per backbone.",
        "- Accuracy: the held-out accuracy of the head(s) `select_action` uses (`inference_head=mean`), "
        "mean ± std over training seeds. Best score: the best episode over all seeds. Average score: "
        "mean ± std over training seeds of each seed's mean score. The claims below compare backbones "
        "game by game on the same game seeds instead, with standard errors.",
        *(
            [
                f"- Expert scores: taken from `{info['expert_from']}`, a `swinplus-pipeline` report played on "
                "the same game seeds with the same protocol, not played again; the random agent is played here."
            ]
            if info.get("expert_from")
            else []
        ),
        "",
        "| Model | Accuracy (ours) | Best score (ours) | Avg. score (ours) | Accuracy (paper) | "
        "Best (paper) | Avg. (paper) |",
        "|---|---|---|---|---|---|---|",
    ]
    for b in BACKBONES:
        p = PAPER[b]
        lines.append(
            f"| {LABELS[b]} | {100 * s[b]['acc_mean']:.1f} ± {100 * s[b]['acc_std']:.1f} % | "
            f"{s[b]['best']:.0f} | {s[b]['avg_mean']:.1f} ± {s[b]['avg_std']:.1f} | {p[0]} % | {p[1]} | {p[2]} |"
        )
    for name in ("random", "expert"):
        r = ref[name]
        lines.append(
            f"| {name} agent (reference, {r['n']} episodes) | - | {r['max']:.0f} | {r['mean']:.1f} ± {r['std']:.1f}"
            " (over episodes) | - | - | - |"
        )
    lines += [
        "",
        "Per training seed (held-out accuracy / mean score):",
        "",
    ]
    for b in BACKBONES:
        cells = [c for c in info["cells"] if c["backbone"] == b]
        per = ", ".join(f"seed {c['seed']}: {c['heldout']:.3f} / {np.mean(c['scores']):.1f}" for c in cells)
        lines.append(f"- {b}: {per}")
    distinct = sorted({x for c in info["cells"] for x in c["scores"]})
    lines += [
        "",
        "## The paper's claims, checked",
        "",
        *comparisons(s, info["cells"]),
    ]
    dt, rest = s["dt"]["acc_mean"], max(s[b]["acc_mean"] for b in ("swinplus", "swin", "vit"))
    if "heldout_repeat_fraction" in info and dt > rest:
        lines += [
            "",
            f"`dt` has the highest held-out accuracy here, against the paper's lowest. Its accuracy is "
            "measured as it is trained, with the expert's previous actions in the context. The expert "
            f"repeats its previous action in {100 * info['heldout_repeat_fraction']:.1f} % of the held-out "
            "steps, and `dt` reaches about that: it learned to copy the last action (the copycat problem "
            "of behaviour cloning with action history). In the game its context holds its own actions, "
            "so the copying does not help.",
        ]
    if len(distinct) == 1:
        lines += [
            "",
            f"Every checkpoint of every backbone scored exactly {distinct[0]:.0f} in every episode, so at this "
            "budget the game score does not separate the backbones at all: the score claims above are "
            "not separated, no backbone wins. The accuracy rows are the only comparison this "
            "run supports. docs/main_job.md describes the failure mode (the policy holds one direction "
            "into a wall until the ghosts take every life) and what longer training does to it.",
        ]
    else:
        lines += _stuck_backbones(info["cells"])
    lines += [
        "",
        "## Plots",
        "",
        f"![learning curves]({plots}/curves.png)",
        "",
        f"![score distributions]({plots}/scores.png)",
        "",
        "## Checkpoints",
        "",
        "Each cell's checkpoint is a hub-format folder (`config.json`, `model.safetensors`, processor "
        "JSON + safetensors, `README.md` model card with the figures above) under the run folder:",
        "",
    ]
    lines += [f"- `{c['checkpoint']}`" for c in info["cells"]]
    lines.append("")
    path.write_text("\n".join(lines))


def _stuck_backbones(cells: list[dict]) -> list[str]:
    """A paragraph on the backbones whose every game ended on one score (a policy that does not play),
    with their last logged training loss per head, beside the others' (a loss near ln(actions) is a
    guess)."""

    def last_head_losses(backbone: str) -> list[float]:
        mine = [c["curves"][-1] for c in cells if c["backbone"] == backbone and c["curves"]]
        return [v for r in mine for k, v in r.items() if k.startswith("loss_h")]

    distinct = {b: {x for c in cells if c["backbone"] == b for x in c["scores"]} for b in BACKBONES}
    stuck = {b: v for b, v in distinct.items() if len(v) == 1}
    if not stuck:
        return []
    losses = ", ".join(f"{b} {np.mean(x):.2f}" for b in BACKBONES if (x := last_head_losses(b)))
    return [
        "",
        f"{', '.join(f'`{b}`' for b in stuck)} scored exactly "
        f"{' / '.join(sorted({f'{next(iter(v)):.0f}' for v in stuck.values()}))} in every game of every "
        "seed: they do "
        "not play at this budget (docs/main_job.md's failure mode: one direction held into a wall until "
        "the ghosts take every life), so the claims above compare playing backbones with ones that do not."
        + (f" Last logged training loss per head, mean over seeds and heads: {losses}." if losses else ""),
    ]


def _budget_note(info: dict) -> str:
    main_job = SCALES["default"]
    if info["steps"] == main_job.steps and info["batch_size"] == main_job.batch_size:
        return ": the main job's budget"
    return f"; the main job trains {main_job.steps} steps x batch {main_job.batch_size}"


def _policy_line(info: dict) -> str:
    recipe = info.get("policy_recipe", "paper")
    what = (
        "the main job's playing recipe at the learning rate of Table 3 (docs/quality.md)"
        if recipe == "playing"
        else "the paper's Table 3 configuration"
    )
    flags = {c["backbone"]: " ".join(c.get("policy_args", [])) for c in info["cells"]}
    per = "; ".join(f"{b}: `{f}`" for b, f in flags.items() if f)
    return f"`--policy-recipe {recipe}`, {what}" + (f" ({per})" if per else "")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--dataset.root", dest="dataset_root", type=Path, default=Path("runs/main/data/round0")
    )
    parser.add_argument("--dataset.repo_id", dest="repo_id", default=REPO_ID)
    parser.add_argument(
        "--agc-root", type=Path, help="convert this AGC release (agc-to-lerobot) and use it as the dataset"
    )
    parser.add_argument("--output", type=Path, default=Path("runs/table4"))
    parser.add_argument("--backbones", default=",".join(BACKBONES), help="comma-separated subset")
    parser.add_argument("--seeds", default="1,2,3", help="training seeds, comma-separated (>= 3 for Table 4)")
    parser.add_argument(
        "--policy-recipe",
        choices=POLICY_RECIPES,
        default="playing",
        help="playing: the main job's policy flags (default); paper: Table 3's configuration",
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
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S", force=True)

    backbones = [b for b in args.backbones.split(",") if b]
    unknown = set(backbones) - set(BACKBONES)
    if unknown:
        raise SystemExit(f"error: unknown backbone(s) {sorted(unknown)}; choose from {BACKBONES}")
    seeds = [int(s) for s in args.seeds.split(",")]
    args.output = args.output.resolve()
    if args.render_only:
        info = json.loads((args.output / "results.json").read_text())
        if "heldout_repeat_fraction" not in info and (args.dataset_root / "data").is_dir():
            info["heldout_repeat_fraction"] = repeat_fraction(args.dataset_root, info["heldout_episodes"])
        render(info, args.output, args.docs)
        return
    if args.steps is not None and args.epochs is not None:
        raise SystemExit("error: pass --steps or --epochs, not both")
    for name in ("steps", "epochs", "batch_size", "eval_episodes", "jobs"):
        value = getattr(args, name)
        if value is not None and value <= 0:
            raise SystemExit(f"error: --{name.replace('_', '-')} must be > 0, got {value}")
    prepare_output(args)
    t_start = time.perf_counter()

    if args.agc_root:
        args.dataset_root = args.output / "dataset"
    if args.agc_root and not (args.resume and (args.dataset_root / "meta" / "info.json").is_file()):
        shutil.rmtree(args.dataset_root, ignore_errors=True)
        run(
            [
                bin_path("agc-to-lerobot"),
                str(args.agc_root),
                "--game",
                "mspacman",
                "--output",
                str(args.dataset_root),
            ]
            + ["--repo-id", args.repo_id],
            args.output / "convert.log",
        )
    args.dataset_root = args.dataset_root.resolve()
    if not (args.dataset_root / "meta" / "info.json").is_file():
        raise SystemExit(
            f"error: {args.dataset_root} is not a LeRobot dataset (run swinplus-pipeline first, or pass "
            "--dataset.root / --agc-root)"
        )
    from lerobot.datasets import LeRobotDatasetMetadata

    from .validation import heldout_episodes

    meta = LeRobotDatasetMetadata(args.repo_id, root=args.dataset_root)
    held = heldout_episodes(meta, EVAL_SPLIT)
    lengths = list(meta.episodes["length"])
    train_frames = sum(n for e, n in enumerate(lengths) if e not in held)
    if args.epochs is not None:
        steps = max(1, math.ceil(args.epochs * train_frames / args.batch_size))
    else:
        steps = args.steps or SCALES["default"].steps
    per_seed = {
        s: cell_game_seeds(args.seed, args.eval_episodes, i, args.game_seeds) for i, s in enumerate(seeds)
    }
    game_seeds = sorted({g for gs in per_seed.values() for g in gs})

    jobs = job_order(backbones, seeds)
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(train_one, args, b, s, steps, per_seed[s]) for b, s in jobs]
        # The reference agents play on this thread meanwhile (they are light next to training).
        random_scores, expert_scores = reference_scores(args, game_seeds)
        cells = [f.result() for f in futures]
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
        "protocol": "ALE MsPacman-v5 through `lerobot-eval --env.type=atari` (frameskip 4, sticky actions "
        f"0.25, to game over), game seeds {game_seeds[0]}..{game_seeds[-1]} for every backbone and agent"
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
    }
    info["heldout_repeat_fraction"] = repeat_fraction(args.dataset_root, held)
    (args.output / "results.json").write_text(json.dumps(info, indent=1))
    render(info, args.output, args.docs)
    logger.info("done in %.1f min: %s", info["wall_s"] / 60, args.output / "results.json")


def render(info: dict, output: Path, docs: Path | None) -> None:
    """Plots and results.md from a results.json's content (`--render-only` re-runs just this)."""
    cells = info["cells"]
    backbones = [b for b in BACKBONES if any(c["backbone"] == b for c in cells)]
    plots_dir = output / "plots"
    plots_dir.mkdir(exist_ok=True)
    plot_learning_curves(cells, plots_dir / "curves.png")
    by_agent = {b: [s for c in cells if c["backbone"] == b for s in c["scores"]] for b in backbones}
    plot_scores({**by_agent, **info["reference_scores"]}, plots_dir / "scores.png")
    if set(backbones) != set(BACKBONES):
        logger.info("not every backbone ran: no results.md (the plots are in %s)", plots_dir)
        return
    info["summary"] = {b: summarise(cells, b) for b in BACKBONES}
    write_results(output / "results.md", "plots", info)
    if docs:
        shutil.copytree(plots_dir, docs / "results", dirs_exist_ok=True)
        write_results(docs / "results.md", "results", info)


def prepare_output(args: argparse.Namespace) -> None:
    """An empty output folder, or with `--resume` the interrupted run's (same flags, named if not)."""
    state = args.output / STATE_FILE
    if args.resume:
        if not state.is_file():
            raise SystemExit(f"error: --resume: {args.output} holds no {STATE_FILE} (run without --resume)")
        differ = changed_flags(json.loads(state.read_text()), flag_values(args, NOT_COMPARED))
        if differ:
            raise SystemExit("error: --resume: flags differ from the interrupted run's: " + "; ".join(differ))
        return
    if args.output.exists() and any(args.output.iterdir()):
        if not args.overwrite:
            raise SystemExit(
                f"error: {args.output} is not empty (pass --overwrite to replace it, or --resume to continue it)"
            )
        shutil.rmtree(args.output)
    args.output.mkdir(parents=True, exist_ok=True)
    write_json_atomic(state, flag_values(args, NOT_COMPARED))


def reference_scores(args: argparse.Namespace, game_seeds: list[int]) -> tuple[list[float], list[float]]:
    """The random agent's and the expert's scores on `game_seeds` (kept in `references.json`, so a
    resumed run does not play them again)."""
    path = args.output / "references.json"
    if args.resume and path.is_file():
        kept = json.loads(path.read_text())
        return kept["random"], kept["expert"]
    random_scores = baseline_scores("random", game_seeds, _env_kwargs(args))
    expert_scores = _reference_expert(args.reference_report, game_seeds)
    if expert_scores is None:
        expert_scores = baseline_scores("expert", game_seeds, _env_kwargs(args), workers=BASELINE_WORKERS)
    write_json_atomic(path, {"random": random_scores, "expert": expert_scores})
    return random_scores, expert_scores


def _env_kwargs(args: argparse.Namespace) -> dict:
    return {"max_episode_steps": args.max_episode_steps} if args.max_episode_steps else {}


def _reference_expert(report: Path | None, seeds: list[int]) -> list[float] | None:
    """The expert's scores on `seeds` from a main-job report played with the same protocol."""
    if report is None:
        return None
    per = json.loads(report.read_text())["per_episode"]
    by_seed = dict(zip(per["seeds"], per["expert"], strict=False))
    if not all(s in by_seed for s in seeds):
        raise SystemExit(f"error: {report} has no expert scores for all of seeds {seeds[0]}..{seeds[-1]}")
    return [float(by_seed[s]) for s in seeds]


if __name__ == "__main__":
    main()
