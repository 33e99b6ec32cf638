"""What swinplus-table4 writes from its cells: the learning curves and score plots, and `results.md`
(the table next to the paper's, the claims decided with their standard errors: `claims.py`)."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np

from ..recipes import SCALES
from ..report import plot_scores
from .cells import BACKBONES, EVAL_SPLIT, ROWS, SWEPT, row_backbone
from .claims import comparisons, summarise

logger = logging.getLogger("swinplus-table4")

LABELS = {
    "swinplus": "Preprocessor + Swin Transformer+ + Action model (proposed)",
    "swin": "Preprocessor + Swin Transformer + Action model",
    "vit": "Preprocessor + Vision Transformer + Action model",
    "dt": "Preprocessor + Decision Transformer + Action model",
    "swinplus-noshift": "Preprocessor + Swin Transformer+ with its shifts off + Action model (ablation)",
}

# Table 4 of the paper: accuracy (%), best evaluation score, average evaluation score.
PAPER = {
    "swinplus": (86.4, 1700, 286),
    "swin": (98.0, 780, 60),
    "vit": (95.1, 500, 227),
    "dt": (23.6, 680, 251),
}


def plot_learning_curves(cells: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_l, ax_a) = plt.subplots(1, 2, figsize=(12, 4.5))
    for i, backbone in enumerate(ROWS):
        for cell in (c for c in cells if c["backbone"] == backbone):
            steps = [r["step"] for r in cell["curves"]]
            label = backbone if cell["seed"] == min(c["seed"] for c in cells) else None
            ax_l.plot(steps, [r["loss"] for r in cell["curves"]], color=f"C{i}", lw=1, label=label)
            ax_a.plot(steps, [r["acc"] for r in cell["curves"]], color=f"C{i}", lw=1, label=label)
    ax_l.set(xlabel="step", ylabel="Eq. 6 loss", title="training loss (one line per seed)")
    ax_a.set(xlabel="step", ylabel="accuracy", title="training accuracy, mean of heads", ylim=(0, 1))
    for ax in (ax_l, ax_a):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_results(path: Path, plots: str, info: dict, sweep: list[str] | None = None) -> None:
    """results.md from a results.json's content; `sweep` is the sweep's table (`read_sweep_table`)."""
    s = info["summary"]
    ref = info["reference"]
    n = info["episodes_per_ckpt"]
    games = "" if n == 30 else f", and each checkpoint plays {n} games (the main job's plays 30)"
    lines = [
        "# Table 4 on our data: Swin+ against Swin, ViT and Decision Transformer",
        "",
        "Produced by the committed script:",
        "",
        f"    {info['command']}",
        "",
        f"Machine: {info['machine']}. {_time_line(info)}",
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
        f"recorded apart), and the training seeds are {info['seeds']} (the main job's is 1000){games}, so "
        "the swinplus row is not the main job's report figure.",
        f"- Game: {info['protocol']}; {info['episodes_per_ckpt']} episodes per checkpoint, so "
        f"{info['episodes_per_ckpt'] * len(info['seeds'])} per backbone.",
        "- Accuracy: the held-out accuracy of the head(s) `select_action` uses (the mean of the six heads), "
        "mean ± std over training seeds. Best score: the best episode over all seeds. Average score: "
        "mean ± std over training seeds of each seed's mean score. The claims below pair backbones by "
        "training seed and by game seed instead, with standard errors over training seeds.",
        *(
            [
                f"- Expert scores: taken from `{info['expert_from']}`, a `swinplus-pipeline` report played on "
                "the same game seeds with the same protocol, not played again; the random agent is played here."
            ]
            if info.get("expert_from")
            else []
        ),
        "",
        "- Above random: games of a checkpoint that scored more than the random agent on the same game "
        "seed, the fewest over the row's checkpoints (a row plays when that is >= "
        f"{PLAYS_FRACTION:.0%} of its games: 28 of 30).",
        "",
        "| Model | Accuracy (ours) | Best score (ours) | Avg. score (ours) | Above random (fewest) | "
        "Accuracy (paper) | Best (paper) | Avg. (paper) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for b in s:
        p = PAPER.get(b)
        paper = f"{p[0]} % | {p[1]} | {p[2]}" if p else "- | - | -"
        lines.append(
            f"| {LABELS[b]} | {100 * s[b]['acc_mean']:.1f} ± {100 * s[b]['acc_std']:.1f} % | "
            f"{s[b]['best']:.0f} | {s[b]['avg_mean']:.1f} ± {s[b]['avg_std']:.1f} | "
            f"{_above_random_text(info, b)} | {paper} |"
        )
    for name in ("random", "expert"):
        r = ref[name]
        lines.append(
            f"| {name} agent (reference, {r['n']} episodes) | - | {r['max']:.0f} | {r['mean']:.1f} ± {r['std']:.1f}"
            " (over episodes) | - | - | - | - |"
        )
    lines += [
        "",
        "Per training seed (held-out accuracy / mean score):",
        "",
    ]
    for b in s:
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
    lines += ["", "## Each backbone's recipe and its sweep", "", *sweep_section(info, sweep)]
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

    rows = [b for b in ROWS if any(c["backbone"] == b for c in cells)]
    distinct = {b: {x for c in cells if c["backbone"] == b for x in c["scores"]} for b in rows}
    stuck = {b: v for b, v in distinct.items() if len(v) == 1}
    if not stuck:
        return []
    losses = ", ".join(f"{b} {np.mean(x):.2f}" for b in rows if (x := last_head_losses(b)))
    return [
        "",
        f"{', '.join(f'`{b}`' for b in stuck)} scored exactly "
        f"{' / '.join(sorted({f'{next(iter(v)):.0f}' for v in stuck.values()}))} in every game of every "
        "seed: they do "
        "not play at this budget (docs/main_job.md's failure mode: one direction held into a wall until "
        "the ghosts take every life), so the claims above compare playing backbones with ones that do not."
        + (f" Last logged training loss per head, mean over seeds and heads: {losses}." if losses else ""),
    ]


# The sweep's table in docs/backbones.md sits between these markers; results.md repeats it, so that the
# table and the sweep that chose its recipes are read together (and the sweep has one source).
SWEEP_MARKERS = ("<!-- sweep:table -->", "<!-- /sweep:table -->")
# docs/ of the checkout this module runs from (an editable install); absent in a wheel.
REPO_DOCS = Path(__file__).resolve().parents[3] / "docs"


def read_sweep_table(docs: Path | None) -> list[str] | None:
    """The sweep's markdown table from `docs/backbones.md` (DIR given with `--docs`, else this checkout's
    docs/), or None where there is no such file or block."""
    path = (docs or REPO_DOCS) / "backbones.md"
    if not path.is_file():
        return None
    text = path.read_text()
    start, end = (text.find(m) for m in SWEEP_MARKERS)
    if start < 0 or end < start:
        return None
    return text[start + len(SWEEP_MARKERS[0]) : end].strip().splitlines()


def sweep_section(info: dict, sweep: list[str] | None) -> list[str]:
    """Each row's flags beyond the playing recipe (what its sweep picked, and the row's own), then the
    sweep's points."""
    lines = ["Each row's flags beyond the playing recipe (its sweep's pick, then the row's own):", ""]
    for b in dict.fromkeys(c["backbone"] for c in info["cells"]):
        backbone, own = row_backbone(b)
        cell_args = next(c.get("policy_args", []) for c in info["cells"] if c["backbone"] == b)
        picked = [f for f in cell_args if f in (*SWEPT.get(backbone, ()), *own)]
        lines.append(f"- `{b}`: " + (" ".join(f"`{f}`" for f in picked) or "none"))
    lines += [
        "",
        'The sweep (docs/backbones.md, "The sweep"): one training seed per point at this table\'s budget, '
        "picked on game seeds 2000-2009, never on the test seeds above; the flags column lists each point's "
        "policy flags beyond `--policy.backbone`. The rule: the best mean score; Swin+ and Swin (and the "
        "shift-off row) share the rate with the higher mean of their two points, so that the rows that "
        "isolate the shifts differ only in the backbone.",
        "",
    ]
    return lines + (sweep or ["(the sweep's table is in docs/backbones.md, which this install lacks)"])


# A row plays when each of its checkpoints beats the random agent on at least this share of its games
# (issue 24: 28 of 30).
PLAYS_FRACTION = 28 / 30


def above_random(info: dict, backbone: str) -> list[tuple[int, int]]:
    """(games above the random agent's score on the same game seed, games) per checkpoint of `backbone`.

    The random agent's scores in `reference_scores` are in the order of the sorted game seeds of all
    cells (as swinplus-table4 plays them)."""
    played = sorted({g for c in info["cells"] for g in c["game_seeds"]})
    random = dict(zip(played, info["reference_scores"]["random"], strict=True))
    return [
        (sum(s > random[g] for g, s in zip(c["game_seeds"], c["scores"], strict=True)), len(c["scores"]))
        for c in info["cells"]
        if c["backbone"] == backbone
    ]


def _above_random_text(info: dict, backbone: str) -> str:
    counts = above_random(info, backbone)
    above, games = min(counts, key=lambda x: x[0] / x[1])
    plays = all(a >= PLAYS_FRACTION * n for a, n in counts)
    return f"{above} of {games}" + ("" if plays else " (does not play)")


def _time_line(info: dict) -> str:
    """This invocation's wall time and the cells' own time (a resumed run's wall counts only its part)."""
    cell_h = sum(c.get("total_s", 0.0) for c in info["cells"]) / 3600
    jobs = info.get("jobs", 1)
    return (
        f"Wall time of this invocation {info['wall_s'] / 60:.0f} min (a resumed run's counts only its own "
        f"part). The {len(info['cells'])} cells took {cell_h:.1f} h of one-thread time, {jobs} side by side: "
        f"about {cell_h / jobs:.1f} h of wall time for the whole table run without a break."
    )


def _budget_note(info: dict) -> str:
    main_job = SCALES["default"]
    if info["steps"] == main_job.steps and info["batch_size"] == main_job.batch_size:
        return ": the main job's budget"
    return f"; the main job trains {main_job.steps} steps x batch {main_job.batch_size}"


def _policy_line(info: dict) -> str:
    recipe = info.get("policy_recipe", "paper")
    what = (
        "the main job's playing recipe (docs/quality.md) at the learning rate of Table 3 unless said"
        if recipe == "playing"
        else "the paper's Table 3 configuration"
    )
    swept = {f for flags in SWEPT.values() for f in flags}
    if any(swept & set(c.get("policy_args", [])) for c in info["cells"]):
        what += ', with the flags each backbone\'s sweep picked (docs/backbones.md, "The sweep")'
    flags = {c["backbone"]: " ".join(c.get("policy_args", [])) for c in info["cells"]}
    per = "; ".join(f"{b}: `{f}`" for b, f in flags.items() if f)
    return f"`--policy-recipe {recipe}`, {what}" + (f" ({per})" if per else "")


def render(info: dict, output: Path, docs: Path | None) -> None:
    """Plots and results.md from a results.json's content (`--render-only` re-runs just this)."""
    cells = info["cells"]
    backbones = [b for b in ROWS if any(c["backbone"] == b for c in cells)]
    plots_dir = output / "plots"
    plots_dir.mkdir(exist_ok=True)
    plot_learning_curves(cells, plots_dir / "curves.png")
    by_agent = {b: [s for c in cells if c["backbone"] == b for s in c["scores"]] for b in backbones}
    plot_scores({**by_agent, **info["reference_scores"]}, plots_dir / "scores.png")
    if not set(BACKBONES) <= set(backbones):
        logger.info("not every backbone of the paper ran: no results.md (the plots are in %s)", plots_dir)
        return
    info["summary"] = {b: summarise(cells, b) for b in backbones}
    sweep = read_sweep_table(docs)
    write_results(output / "results.md", "plots", info, sweep)
    if docs:
        shutil.copytree(plots_dir, docs / "results", dirs_exist_ok=True)
        write_results(docs / "results.md", "results", info, sweep)
