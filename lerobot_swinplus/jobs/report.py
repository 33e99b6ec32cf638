"""The main job's report: `report.md` with its plots, and `report.json` with every figure in it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

ANCHORS = (
    "Anchors: behaviour cloning on human AGC data 773.8 (Kanervisto et al. 2020); the AGC human mean "
    "3,041; the paper's Swin+ best 1,700, average 286."
)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_curves(rows: list[dict[str, float]], path: Path, round_starts: list[float] = ()) -> None:
    """Loss and training accuracy per head over all training rounds (dashed lines: a round starts)."""
    plt = _pyplot()
    steps = [r["step"] for r in rows]
    heads = sorted({k[len("loss_h") :] for r in rows for k in r if k.startswith("loss_h")}, key=int)
    fig, (ax_l, ax_a) = plt.subplots(1, 2, figsize=(12, 4.5))
    ax_l.plot(steps, [r["loss"] for r in rows], "k-", lw=2, label="total (Eq. 6)")
    for h in heads:
        ax_l.plot(steps, [r[f"loss_h{h}"] for r in rows], lw=1, label=f"head {h}")
        ax_a.plot(steps, [r[f"acc_h{h}"] for r in rows], lw=1, label=f"head {h}")
    ax_a.plot(steps, [r["acc"] for r in rows], "k-", lw=2, label="mean of heads")
    ax_l.set(xlabel="step", ylabel="cross-entropy", title="training loss")
    ax_a.set(xlabel="step", ylabel="accuracy", title="training accuracy (per batch window)", ylim=(0, 1))
    for ax in (ax_l, ax_a):
        for x in round_starts:
            ax.axvline(x, color="grey", ls="--", lw=0.8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_scores(scores: dict[str, list[float]], path: Path, game: str = "Ms. Pac-Man") -> None:
    """Box plot of per-episode scores, one box per agent, the episodes scattered over it."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.boxplot(list(scores.values()), tick_labels=list(scores.keys()), showmeans=True)
    for i, vals in enumerate(scores.values(), start=1):
        jitter = np.random.default_rng(i).uniform(-0.1, 0.1, len(vals))
        ax.scatter(np.full(len(vals), i) + jitter, vals, s=8, alpha=0.5)
    ax.set(ylabel="game score", title=f"{game} score per episode (same seeds)")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_filmstrip(log: dict[str, np.ndarray], path: Path, title: str, frames: int = 8) -> None:
    """Up to `frames` screens of one logged episode, evenly spaced from the start to the last
    screen, each with its decision index and the score so far (`episode_log.read_episode_logs`)."""
    plt = _pyplot()
    n = len(log["snapshot_steps"])
    k = min(frames, n)
    picks = sorted({round(i * (n - 1) / max(1, k - 1)) for i in range(k)})
    fig, axes = plt.subplots(1, len(picks), figsize=(1.9 * len(picks), 3.1), squeeze=False)
    for ax, i in zip(axes[0], picks, strict=True):
        ax.imshow(log["snapshots"][i])
        ax.set_title(f"t={log['snapshot_steps'][i]}\nscore {log['running_score'][i]:.0f}", fontsize=8)
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_actions(fractions: dict[str, list[float]], names: list[str], path: Path) -> None:
    """Share of decisions per class, one bar group per class, one bar per agent."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    width = 0.8 / max(1, len(fractions))
    x = np.arange(len(names))
    for j, (agent, frac) in enumerate(fractions.items()):
        ax.bar(x + (j - (len(fractions) - 1) / 2) * width, frac, width, label=agent)
    ax.set_xticks(x, names)
    ax.set(ylabel="share of decisions", title="actions pressed over the evaluation episodes (same seeds)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _watch_lines(watch: dict[str, Any]) -> list[str]:
    """The report section that shows what the agent does: filmstrips, actions, videos."""
    lines = ["## What the agent does", ""]
    for strip in watch["filmstrips"]:
        lines += [
            f"{strip['label'].capitalize()} evaluated episode: seed {strip['seed']}, score {strip['score']:.0f}, "
            f"{strip['decisions']} decisions.",
            "",
            f"![{strip['label']} episode]({strip['file']})",
            "",
        ]
    lines += ["![actions](actions.png)", ""]
    shares = ", ".join(
        f"{agent}: " + " ".join(f"{n} {f:.0%}" for n, f in zip(watch["action_names"], frac, strict=True))
        for agent, frac in watch["actions"].items()
    )
    lines += [f"Share of decisions per action ({shares}).", ""]
    if watch["videos"]:
        lines.append(
            "lerobot-eval's videos (its first episodes): "
            + ", ".join(f"[seed {v['seed']} ({v['score']:.0f})]({v['file']})" for v in watch["videos"])
            + "."
        )
        lines.append("")
    lines += _life_end_lines(watch.get("life_ends"))
    if watch.get("mismatch"):
        lines += [f"Warning: the env's episode logs and lerobot-eval disagree on {watch['mismatch']}.", ""]
    return lines


def _life_end_lines(ends: dict[str, Any] | None) -> list[str]:
    """What ended each of the policy's lives (`game/life_ends.py`), from the env's episode logs."""
    if not ends:
        return []
    th = ends["thresholds"]
    lost = (
        f"The policy lost {ends['lives_lost']} lives in its {ends['games']} games; "
        f"{ends['games_to_the_step_limit']} game(s) reached the step limit with lives left."
    )
    if th is None:  # ALE's lives alone
        c = ends["causes"]["life lost"]
        lived = f"{c['median_lived']:.0f}" if c["median_lived"] is not None else "-"
        points = f"{c['median_points']:.0f}" if c["median_points"] is not None else "-"
        return [
            "## Lives",
            "",
            f"{lost} Median decisions lived: {lived}; median points per life: {points}.",
            "",
        ]
    lines = [
        "## What ended each life",
        "",
        f"{lost} A ghost takes "
        "every life; what the player did before the catch (read from the episode logs' RAM, which the "
        f"policy never sees): *stalled* = no points in the {th['stall_decisions']} playable decisions "
        "before it (walking emptied corridors; the frozen pause before a life's first move not counted), "
        f"*dithering* = >= {th['dither_reversals']} heading reversals in the "
        f"last {th['dither_decisions']}, else *caught while scoring*.",
        "",
        "| what ended the life | lives | share | median decisions lived | median points in that life |",
        "|---|---|---|---|---|",
    ]
    for cause, c in ends["causes"].items():
        share = c["lives"] / ends["lives_lost"] if ends["lives_lost"] else 0.0
        lived = f"{c['median_lived']:.0f}" if c["median_lived"] is not None else "-"
        points = f"{c['median_points']:.0f}" if c["median_points"] is not None else "-"
        lines.append(f"| {cause} | {c['lives']} | {share:.0%} | {lived} | {points} |")
    short = {"stalled": "S", "dithering": "D", "caught while scoring": "C"}
    lines += [
        "",
        "Per game, in order (S stalled, D dithering, C caught while scoring): "
        + ", ".join(
            f"{seed} {''.join(short[c] for c in causes) or '-'}" for seed, causes in ends["per_game"].items()
        )
        + ".",
        "",
    ]
    return lines


def _onpolicy_lines(info: dict[str, Any]) -> list[str]:
    """Agreement with the expert on the expert's states (held out) and on the policy's own states."""
    on = info.get("onpolicy")
    if not on or on["policy_agreement"] is None:
        return []
    seeds = f"seeds {on['seed']}..{on['seed'] + on['episodes'] - 1}"
    scores = on["scores"]
    return [
        "## Agreement with the expert on the policy's own states",
        "",
        f"The last checkpoint played {on['episodes']} games ({seeds}, outside the evaluation's) through "
        "`agc-record --policy --beta 0`: the policy pressed every button while the expert labelled each "
        "state it reached (frozen boards left out). Where imitation compounds its errors, the policy's "
        "own states are where it agrees less.",
        "",
        "| states | decisions | agreement with the expert |",
        "|---|---|---|",
        f"| the expert's (held-out episode), mean of heads | {info['heldout']['frames']} | "
        f"{info['heldout']['mean']:.3f} |",
        f"| the policy's own ({seeds}) | {on['policy_labelled']} | {on['policy_agreement']:.3f} |",
        "",
        f"Its scores in those games: mean {np.mean(scores):.1f} +- {np.std(scores):.1f} "
        f"({min(scores):.0f}-{max(scores):.0f}).",
        "",
    ]


def _score_row(name: str, st: dict[str, float]) -> str:
    return f"| {name} | {st['n']} | {st['mean']:.1f} | {st['std']:.1f} | {st['min']:.0f} | {st['max']:.0f} |"


def _batch_line(rec: dict[str, Any]) -> str:
    n = rec.get("train_processes", 1)
    if n == 1:
        return f"Batch {rec['batch_size']} per step, one lerobot-train process."
    return (
        f"Batch {rec['batch_size']} per step on each of {n} lerobot-train processes (`accelerate launch`, "
        f"data-parallel, one thread each): {rec['effective_batch_size']} samples per step."
    )


def _candidate_lines(round0: dict[str, Any]) -> list[str]:
    """Round 0's candidates and the selection games that chose among them (none for one candidate)."""
    cands = round0.get("candidates")
    if not cands:
        return []
    sel = round0["select"]
    seeds = f"seeds {sel['seed']}..{sel['seed'] + sel['episodes'] - 1}"
    lines = [
        "",
        f"Round 0 trained {len(cands)} candidates side by side (one thread each; the train minutes above "
        f"are for all of them). Each played {sel['episodes']} selection games on {seeds} (not the "
        "evaluation's seeds), and the job kept the one with the highest mean; every later figure is "
        "that candidate's.",
        "",
        "| candidate | training seed | selection mean | kept |",
        "|---|---|---|---|",
    ]
    for k, c in enumerate(cands):
        lines.append(f"| {k} | {c['train_seed']} | {c['select_mean']:.1f} | {'yes' if c['kept'] else ''} |")
    return lines


def write_report(out: Path, info: dict[str, Any]) -> Path:
    """Write `out/report.md` and `out/report.json` from the job's figures; returns the .md path."""
    d, rec = info["data"], info["recipe"]
    lines = [
        "# swinplus main job report",
        "",
        f"Command: `{info['command']}`",
        f"Machine: {info['machine']}; total time {info['timings']['total_s'] / 60:.1f} min.",
        "",
        f"Recipe `{rec['name']}`: {rec['description']}",
        f"Policy flags: `{' '.join(rec['policy_args']) or '(Table 3 defaults)'}`.",
        "",
        "## Data",
        f"- source: {d['source']}",
        f"- expert demonstrations: {d['expert_episodes']} episodes, mean score {d['expert_mean_score']:.0f}, "
        f"{d['expert_decisions']} decisions of which {d['expert_frozen']} on frozen boards "
        f"(marked frozen, dropped by agc-to-lerobot): {d['expert_frames']} training frames; "
        f"exploration noise {rec['noise']}",
        f"- episodes differ: the longest common prefix of labelled decisions between two recorded "
        f"episodes is {d['max_common_prefix']}",
        f"- held-out: {d['heldout_frames']} frames of {d['heldout_episodes']} expert episode(s) recorded "
        f"apart (seed {d['heldout_seed']}, no-op phase {d['heldout_phase']}); "
        f"{d['heldout_repeated']} of them also occur among the training frames",
        "",
        "## Training rounds",
        "",
        "Round 0 is behaviour cloning on the expert's demonstrations; each DAgger round records episodes "
        "in which the latest checkpoint acts (the expert with probability beta) and the expert labels "
        "every visited state, adds them to the data and continues training from that checkpoint "
        "(`lerobot-train --policy.path`). The policy's score in a round is that of the episodes it played "
        "while recording them (recording seeds, not the evaluation seeds). " + _batch_line(rec),
        "",
        "| round | data frames | new frames | steps | train min | policy acting: episodes | mean score | actors |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in info["rounds"]:
        played = r.get("played")
        lines.append(
            f"| {r['round']} | {r['frames']} | {r['new_frames']} | {r['steps']} | {r['train_s'] / 60:.1f} | "
            + (
                f"{played['episodes']} | {played['mean_score']:.0f} | {played['actors']} |"
                if played
                else "- | - | expert only |"
            )
        )
    lines += _candidate_lines(info["rounds"][0])
    lines += [
        "",
        "![training curves](curves.png)",
        "",
        "## Held-out accuracy",
        "",
        f"{info['heldout']['frames']} frames of the held-out episode(s), last checkpoint.",
        "",
        "| head | " + " | ".join(info["heldout"]["heads"]) + " | mean of heads (played) |",
        "|---" * (len(info["heldout"]["heads"]) + 2) + "|",
        "| accuracy | "
        + " | ".join(f"{v:.3f}" for v in info["heldout"]["heads"].values())
        + f" | {info['heldout']['mean']:.3f} |",
        "",
        *_onpolicy_lines(info),
        "## Game score",
        "",
        f"Protocol: {info['protocol']}.",
        "",
        "| agent | episodes | mean | std | min | max |",
        "|---|---|---|---|---|---|",
        *(_score_row(name, st) for name, st in info["scores"].items()),
        "",
        f"swinplus beats the random agent on {info['beats_random']} of {len(info['per_episode']['seeds'])} seeds.",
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
    lines.append("")
    if info.get("watch"):
        lines += _watch_lines(info["watch"])
    lines += [info.get("anchors", ANCHORS), ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    (out / "report.json").write_text(json.dumps(info, indent=2))
    return path
