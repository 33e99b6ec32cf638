"""The Table 4 figures per backbone, and the paper's claims about them checked with error bars.

A cell is one (backbone, training seed) run as `swinplus-table4` keeps it: `heldout` (its held-out
accuracy), `scores` (its games) and `game_seeds` (the seed of each game). A claim "A > B" is called
only when the difference is beyond `SEPARATION` standard errors; closer than that it is "not
separated", which is also what exact ties are (every backbone scoring 60 used to read as "does not
agree", as if another backbone had won).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# Standard errors a difference must exceed before a claim is called either way (about a 95 % test).
SEPARATION = 2.0
AGREES, DISAGREES, UNSEPARATED = "agrees", "does not agree", "not separated"
NAMES = {
    "swinplus": "Swin+",
    "swin": "Swin",
    "vit": "ViT",
    "dt": "DT",
    "swinplus-noshift": "Swin+ (shifts off)",
}


def summarise(cells: list[dict], backbone: str) -> dict:
    """One backbone's row: accuracy and average score as mean / std over its training seeds."""
    mine = [c for c in cells if c["backbone"] == backbone]
    seed_means = [float(np.mean(c["scores"])) for c in mine]
    acc = [c["heldout"] for c in mine]
    all_scores = [s for c in mine for s in c["scores"]]
    return {
        "acc_mean": float(np.mean(acc)),
        "acc_std": float(np.std(acc)),
        "accs": acc,
        "best": float(max(all_scores)),
        "avg_mean": float(np.mean(seed_means)),
        "avg_std": float(np.std(seed_means)),
        "seed_means": seed_means,
        "episodes": len(all_scores),
    }


def paired_score_difference(cells: list[dict], a: str, b: str) -> tuple[float, float, int]:
    """Mean and standard error of (score of `a` - score of `b`) over the games both played with the
    same training seed and game seed, and how many such pairs there are.

    Pairing by game seed takes the seeds' own difficulty out of the comparison; with one game per
    seed the pairs are independent, so the standard error is std / sqrt(N).
    """

    def keyed(backbone: str) -> dict[tuple[int, int], float]:
        return {
            (c["seed"], g): float(s)
            for c in cells
            if c["backbone"] == backbone
            for g, s in zip(c["game_seeds"], c["scores"], strict=True)
        }

    ka, kb = keyed(a), keyed(b)
    d = np.array([ka[k] - kb[k] for k in sorted(ka.keys() & kb.keys())])
    if len(d) < 2:
        raise ValueError(f"{a} and {b} share {len(d)} (training seed, game seed) pairs; need >= 2")
    return float(d.mean()), float(d.std(ddof=1) / np.sqrt(len(d))), len(d)


def accuracy_difference(summary: dict[str, dict], a: str, b: str) -> tuple[float, float]:
    """Mean and standard error of (accuracy of `a` - accuracy of `b`) over training seeds (unpaired:
    a seed means nothing shared across architectures)."""
    xa, xb = np.asarray(summary[a]["accs"]), np.asarray(summary[b]["accs"])
    var = sum(x.var(ddof=1) / len(x) if len(x) > 1 else 0.0 for x in (xa, xb))
    return float(xa.mean() - xb.mean()), float(np.sqrt(var))


def verdict(diff: float, se: float) -> str:
    """AGREES when `diff` > 0 beyond SEPARATION standard errors, DISAGREES when < 0 beyond them."""
    if diff > 0 and diff > SEPARATION * se:
        return AGREES
    if diff < 0 and -diff > SEPARATION * se:
        return DISAGREES
    return UNSEPARATED


def combine(verdicts: list[str]) -> str:
    """A claim over several rivals: it agrees only if it agrees against each of them, and fails if
    any rival is separated the other way."""
    if DISAGREES in verdicts:
        return DISAGREES
    return AGREES if all(v == AGREES for v in verdicts) else UNSEPARATED


def comparisons(summary: dict[str, dict], cells: list[dict]) -> list[str]:
    """The paper's claims about Table 4, each checked against our figures (one markdown bullet each)."""
    out = []

    def claim(text: str, pairs: list[tuple[str, str]], diff: Callable, unit: str) -> None:
        parts, verdicts = [], []
        for a, b in pairs:
            d, se, *rest = diff(a, b)
            verdicts.append(verdict(d, se))
            digits = 1 if unit == "points" else 0
            parts.append(f"{NAMES[a]} - {NAMES[b]} {d:+.{digits}f} ± {se:.{digits}f}")
        how = (
            "held-out accuracy in percentage points, ± one standard error over training seeds"
            if unit == "points"
            else f"score per game, paired over {rest[0]} games on the same game seeds, ± one standard error"
        )
        out.append(f"- {text}: **{combine(verdicts)}** here ({'; '.join(parts)}; {how}).")

    def acc(a: str, b: str) -> tuple[float, float]:
        d, se = accuracy_difference(summary, a, b)
        return 100 * d, 100 * se

    def score(a: str, b: str) -> tuple[float, float, int]:
        return paired_score_difference(cells, a, b)

    claim(
        "Swin+ has lower accuracy than Swin and ViT (paper: 86.4 % vs 98.0 % and 95.1 %)",
        [("swin", "swinplus"), ("vit", "swinplus")],
        acc,
        "points",
    )
    claim(
        "DT has by far the lowest accuracy (paper: 23.6 %)",
        [(b, "dt") for b in ("swinplus", "swin", "vit")],
        acc,
        "points",
    )
    claim(
        "Swin+ has the highest average score (paper: 286 vs 60, 227, 251)",
        [("swinplus", b) for b in ("swin", "vit", "dt")],
        score,
        "score",
    )
    claim(
        "Swin+ scores more on average than Swin (paper: 286 vs 60, the augmentation's effect)",
        [("swinplus", "swin")],
        score,
        "score",
    )
    if "swinplus-noshift" in summary:
        claim(
            "The shifts act as augmentation: Swin+ scores more than the same blocks, conv encoder and "
            "padding mask with the shifts off (not a claim of the paper's table, its explanation)",
            [("swinplus", "swinplus-noshift")],
            score,
            "score",
        )
    # A best episode is one draw from the tail: no standard error, so it is called on the plain
    # comparison and said to be weak evidence.
    best = {b: summary[b]["best"] for b in ("swinplus", "swin", "vit", "dt")}
    rivals = max(best[b] for b in ("swin", "vit", "dt"))
    called = verdict(best["swinplus"] - rivals, 0.0)
    out.append(
        "- Swin+ has the highest best score (paper: 1700 vs 780, 500, 680): "
        f"**{called}** here ({', '.join(f'{NAMES[b]} {v:.0f}' for b, v in best.items())}; "
        "the best of 30 games has no error bar, so this is the weakest of the checks)."
    )
    return out
