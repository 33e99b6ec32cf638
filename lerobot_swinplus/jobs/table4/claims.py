"""The Table 4 figures per backbone, and the paper's claims about them checked with error bars.

A cell is one (backbone, training seed) run as `swinplus-table4` keeps it: `heldout` (its held-out
accuracy), `scores` (its games) and `game_seeds` (the seed of each game). A claim "A > B" is called
only when the difference is beyond `SEPARATION` standard errors over training seeds (each seed's
difference paired by game seed); closer than that it is "not separated", which is also what exact
ties are (every backbone scoring 60 used to read as "does not agree", as if another backbone had won).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# Standard errors a difference must exceed before a claim is called either way: about a 95 % test
# with many training seeds, about 90 % with six (Student's t with 5 degrees of freedom).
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
        "best": float(max(all_scores)),
        "avg_mean": float(np.mean(seed_means)),
        "avg_std": float(np.std(seed_means)),
        "seed_means": seed_means,
        "episodes": len(all_scores),
    }


def by_seed(cells: list[dict], backbone: str) -> dict[int, dict]:
    """`backbone`'s cells by training seed."""
    return {c["seed"]: c for c in cells if c["backbone"] == backbone}


def _over_seeds(per_seed: list[float]) -> tuple[float, float]:
    """Mean and standard error over training seeds (NaN with one seed: no spread to measure)."""
    d = np.asarray(per_seed, dtype=float)
    se = float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")
    return float(d.mean()), se


def paired_score_difference(cells: list[dict], a: str, b: str) -> tuple[float, float, int, int]:
    """Mean and standard error over training seeds of (score of `a` - score of `b`), and how many
    training seeds and games that rests on.

    Each training seed gives one difference: the mean over the game seeds both of its checkpoints
    played of the game-by-game difference (pairing by game takes the seeds' own difficulty out).
    The standard error is over those per-seed differences, because the training seed, not the game,
    is what dominates a backbone's score (one recipe has scored 1,363-2,019 across seeds); an error
    over games alone would hide that.
    """
    sa, sb = by_seed(cells, a), by_seed(cells, b)
    per_seed, games = [], 0
    for seed in sorted(sa.keys() & sb.keys()):
        ka = dict(zip(sa[seed]["game_seeds"], sa[seed]["scores"], strict=True))
        kb = dict(zip(sb[seed]["game_seeds"], sb[seed]["scores"], strict=True))
        shared = sorted(ka.keys() & kb.keys())
        if shared:
            per_seed.append(float(np.mean([ka[g] - kb[g] for g in shared])))
            games += len(shared)
    if not per_seed:
        raise ValueError(f"{a} and {b} share no (training seed, game seed) pair")
    return (*_over_seeds(per_seed), len(per_seed), games)


def accuracy_difference(cells: list[dict], a: str, b: str) -> tuple[float, float, int]:
    """Mean and standard error over training seeds of (held-out accuracy of `a` - that of `b`),
    paired by training seed (the same split and the same sampling seed for both), and the number of
    seeds."""
    sa, sb = by_seed(cells, a), by_seed(cells, b)
    per_seed = [sa[s]["heldout"] - sb[s]["heldout"] for s in sorted(sa.keys() & sb.keys())]
    if not per_seed:
        raise ValueError(f"{a} and {b} share no training seed")
    return (*_over_seeds(per_seed), len(per_seed))


# A difference this many standard errors large is separated at SEPARATION about 80 % of the time
# (SEPARATION + 0.84): what "no difference larger than X detectable" means in the claims.
DETECTABLE = SEPARATION + 0.84


def verdict(diff: float, se: float) -> str:
    """AGREES when `diff` > 0 beyond SEPARATION standard errors, DISAGREES when < 0 beyond them."""
    if np.isnan(se):
        return UNSEPARATED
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
            d, se, seeds, *games = diff(a, b)
            verdicts.append(verdict(d, se))
            digits = 1 if unit == "points" else 0
            # round first, so that a difference of -0.3 reads +0, not -0
            part = f"{NAMES[a]} - {NAMES[b]} {round(d, digits) + 0.0:+.{digits}f} ± "
            part += f"{se:.{digits}f}" if not np.isnan(se) else "- (one training seed)"
            if verdicts[-1] == UNSEPARATED and not np.isnan(se) and se > 0:
                part += f", no difference beyond ±{DETECTABLE * se:.{digits}f} detectable"
            parts.append(part)
        what = "held-out accuracy in percentage points" if unit == "points" else "score per game"
        over = f"{seeds} training seeds" + (f", {games[0]} games paired by game seed" if games else "")
        how = f"{what}, paired by training seed, ± one standard error over training seeds ({over})"
        out.append(f"- {text}: **{combine(verdicts)}** here ({'; '.join(parts)}; {how}).")

    def acc(a: str, b: str) -> tuple[float, float, int]:
        d, se, n = accuracy_difference(cells, a, b)
        return 100 * d, 100 * se, n

    def score(a: str, b: str) -> tuple[float, float, int, int]:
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
    games = min(sum(len(c["scores"]) for c in cells if c["backbone"] == b) for b in best)
    out.append(
        "- Swin+ has the highest best score (paper: 1700 vs 780, 500, 680): "
        f"**{called}** here ({', '.join(f'{NAMES[b]} {v:.0f}' for b, v in best.items())}; "
        f"the best of each row's {games} games has no error bar, so this is the weakest of the checks)."
    )
    return out
