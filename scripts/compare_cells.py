"""A recipe against a control, paired by training seed and by game: the difference in score and held-out
accuracy with its standard error over training seeds, from the cells of `swinplus-table4` runs.

    .venv/bin/python scripts/compare_cells.py runs/lever_x:swinplus docs/results/cells:swinplus

Each side is `RUN[:ROW]`: a `swinplus-table4` output folder (or the records it keeps under
`docs/results/cells`) and one of its rows (default `swinplus`). A lever is one `swinplus-table4
--backbones swinplus --row-flags 'swinplus=--policy.NAME=VALUE' --seeds 1,2,3 --game-seeds same
--eval-episodes 30` run; Table 4's own Swin+ cells (the main job's playing recipe at lr 1e-3 on the
default recording, training seeds 1-6, game seeds 1000-1029) are its control, so a lever costs three
cells instead of six. Only training seeds both sides ran are paired; a side without a shared seed, or a
seed whose two checkpoints played no common game seed, is an error.
"""

from __future__ import annotations

import argparse

import numpy as np

from lerobot_swinplus.game.life_ends import CAUSES
from lerobot_swinplus.jobs.table4.cells import read_cells
from lerobot_swinplus.jobs.table4.claims import (
    AGREES,
    DETECTABLE,
    DISAGREES,
    UNSEPARATED,
    accuracy_difference,
    paired_score_difference,
    verdict,
)

# The table's verdict on "recipe > control" (claims.SEPARATION standard errors), in this script's words.
WORDS = {AGREES: "recipe higher", DISAGREES: "recipe lower", UNSEPARATED: "not separated"}


def load_side(spec: str, label: str) -> list[dict]:
    """The cells of `RUN[:ROW]`, their `backbone` relabelled `label` so that two runs' rows pair."""
    return [{**c, "backbone": label} for c in read_cells(spec, "compare_cells")[2]]


def report(cells: list[dict]) -> list[str]:
    """Markdown lines: each shared training seed's pair, then the two paired differences."""
    by = {s: {c["backbone"]: c for c in cells if c["seed"] == s} for s in {c["seed"] for c in cells}}
    shared = sorted(s for s, pair in by.items() if len(pair) == 2)
    if not shared:
        raise SystemExit("compare_cells: the two sides share no training seed")
    lines = [
        "| training seed | recipe: score (held-out) | control: score (held-out) | difference |",
        "|---|---|---|---|",
    ]
    for s in shared:
        a, b = by[s]["recipe"], by[s]["control"]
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
    return lines + life_end_lines([by[s]["recipe"] for s in shared], [by[s]["control"] for s in shared])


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


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("recipe", help="RUN[:ROW] of the recipe under test")
    parser.add_argument("control", help="RUN[:ROW] of its control (e.g. docs/results/cells:swinplus)")
    args = parser.parse_args()
    print("\n".join(report(load_side(args.recipe, "recipe") + load_side(args.control, "control"))))


if __name__ == "__main__":
    main()
