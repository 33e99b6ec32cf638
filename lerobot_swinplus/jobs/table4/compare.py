"""`swinplus-compare`: a recipe against a control, paired by training seed and by game: the difference in
score and held-out accuracy with its standard error over training seeds, from the cells of
`swinplus-table4` runs.

    swinplus-compare runs/lever_x:swinplus docs/results/cells:swinplus

Each side is `RUN[:ROW]`: a `swinplus-table4` output folder (or the records it keeps under
`docs/results/cells`) and one of its rows (default `swinplus`). A lever is one `swinplus-table4
--backbones swinplus --row-flags 'swinplus=--policy.NAME=VALUE' --seeds 1,2,3 --game-seeds same
--eval-episodes 30` run; Table 4's own Swin+ cells (the main job's playing recipe at lr 1e-3 on the
default recording, training seeds 1-6, game seeds 1000-1029) are its control, so a lever costs three
cells instead of six. Only training seeds both sides ran are paired; a missing folder, a side without a
shared seed, or a shared seed whose two checkpoints played no common game seed, is an error.

Prints Markdown: each shared seed's mean scores (and held-out accuracies), the paired differences with
their standard errors and the verdict at `claims.SEPARATION` standard errors, and, where both sides'
cells keep them, what ended the lives (`game/life_ends.py`) summed over the paired cells.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ...game.life_ends import CAUSES
from .cells import read_cells
from .claims import (
    AGREES,
    DETECTABLE,
    DISAGREES,
    UNSEPARATED,
    accuracy_difference,
    by_seed,
    paired_score_difference,
    verdict,
)

TOOL = "swinplus-compare"

# The table's verdict on "recipe > control" (claims.SEPARATION standard errors), in this command's words.
WORDS = {AGREES: "recipe higher", DISAGREES: "recipe lower", UNSEPARATED: "not separated"}


def load_side(spec: str, label: str) -> list[dict]:
    """The cells of `RUN[:ROW]`, their `backbone` relabelled `label` so that two runs' rows pair.
    Exits naming the spec when RUN is no folder or its row has no cell."""
    run_dir = spec.partition(":")[0]
    if not Path(run_dir).is_dir():
        raise SystemExit(f"{TOOL}: {spec!r}: no folder {run_dir!r} (a swinplus-table4 output or its records)")
    return [{**c, "backbone": label} for c in read_cells(spec, TOOL)[2]]


def report(cells: list[dict]) -> list[str]:
    """Markdown lines: each shared training seed's pair, then the two paired differences, then the
    life ends of the paired cells (`life_end_lines`)."""
    recipe, control = by_seed(cells, "recipe"), by_seed(cells, "control")
    shared = sorted(recipe.keys() & control.keys())
    if not shared:
        raise SystemExit(f"{TOOL}: the two sides share no training seed")
    if apart := [s for s in shared if not set(recipe[s]["game_seeds"]) & set(control[s]["game_seeds"])]:
        raise SystemExit(f"{TOOL}: training seed(s) {apart}: the two checkpoints played no common game seed")
    lines = [
        "| training seed | recipe: score (held-out) | control: score (held-out) | difference |",
        "|---|---|---|---|",
    ]
    for s in shared:
        a, b = recipe[s], control[s]
        ma, mb = float(np.mean(a["scores"])), float(np.mean(b["scores"]))
        lines.append(
            f"| {s} | {ma:,.1f} ({a['heldout']:.3f}) | {mb:,.1f} ({b['heldout']:.3f}) | {ma - mb:+,.1f} |"
        )
    d, se, n, games = paired_score_difference(cells, "recipe", "control")
    da, sea, _ = accuracy_difference(cells, "recipe", "control")
    called = verdict(d, se)
    bound = f", no difference beyond ±{DETECTABLE * se:,.0f} detectable" if called == UNSEPARATED else ""
    lines += [
        "",
        f"- Score, recipe - control: **{d:+,.1f} ± {se:,.1f}** ({WORDS[called]}{bound}; ± one standard "
        f"error over {n} training seeds, {games} games paired by game seed).",
        f"- Held-out accuracy, recipe - control: {100 * da:+.1f} ± {100 * sea:.1f} percentage points.",
    ]
    return lines + life_end_lines([recipe[s] for s in shared], [control[s] for s in shared])


def life_end_lines(recipe: list[dict], control: list[dict]) -> list[str]:
    """Markdown lines: what ended the lives of each side's games (`game/life_ends.py`), summed over
    the paired cells; none when a side has a cell recorded before cells kept their life ends."""
    if any(c.get("life_ends") is None for c in recipe + control):
        return []

    def counts(cells: list[dict]) -> tuple[dict[str, int], int]:
        lost = sum(c["life_ends"]["lives_lost"] for c in cells)
        return {k: sum(c["life_ends"]["causes"][k]["lives"] for c in cells) for k in CAUSES}, lost

    (a, lost_a), (b, lost_b) = counts(recipe), counts(control)
    lines = [
        "",
        "| what ended the life | recipe: lives (share) | control: lives (share) |",
        "|---|---|---|",
    ]
    for k in CAUSES:
        lines.append(f"| {k} | {a[k]} ({a[k] / max(lost_a, 1):.0%}) | {b[k]} ({b[k] / max(lost_b, 1):.0%}) |")
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog=TOOL, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("recipe", help="RUN[:ROW] of the recipe under test")
    parser.add_argument("control", help="RUN[:ROW] of its control (e.g. docs/results/cells:swinplus)")
    args = parser.parse_args(argv)
    print("\n".join(report(load_side(args.recipe, "recipe") + load_side(args.control, "control"))))


if __name__ == "__main__":
    main()
