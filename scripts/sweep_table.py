"""A backbone sweep's table: one row per cell of one or more `swinplus-table4` runs (the sweep's points,
each passed its flags with `--row-flags`), played on game seeds outside the test seeds 1000-1029.

    .venv/bin/python scripts/sweep_table.py runs/sweep/a runs/sweep/b ...

Per cell: the flags beyond the backbone, the held-out accuracy of the selected head(s) on lerobot-train's
held-out episodes, the last logged training loss (Eq. 6, the heads' weighted sum) and accuracy, and the score (mean +- std, best) of its
games, with the count of games above the random agent on the same seed (`references.json`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def effective_flags(args: list[str]) -> dict[str, str]:
    """`--policy.NAME=VALUE` flags as lerobot-train reads them: a repeated flag's last value wins (a
    sweep point's `--row-flags` after the recipe's)."""
    flags: dict[str, str] = {}
    for arg in args:
        name, _, value = arg.removeprefix("--policy.").partition("=")
        flags[name] = value
    return flags


def cell_rows(run: Path) -> list[str]:
    """Markdown rows for every finished cell (`<row>/seed<S>/cell.json`) of one swinplus-table4 run."""
    random = json.loads((run / "references.json").read_text())["random"]
    rows = []
    for cell_file in sorted(run.glob("*/seed*/cell.json")):
        cell = json.loads(cell_file.read_text())
        scores = np.array(cell["scores"])
        above = int((scores > np.array(random[: len(scores)])).sum())
        flags = " ".join(f"{k}={v}" for k, v in effective_flags(cell["policy_args"][1:]).items())
        last = cell["curves"][-1] if cell["curves"] else {"loss": float("nan"), "acc": float("nan")}
        seeds = cell["game_seeds"]
        rows.append(
            f"| `{cell['backbone']}` | {run.name} | `{flags}` | {cell['seed']} | {cell['heldout']:.3f} | "
            f"{last['loss']:.3f} / {last['acc']:.3f} | {scores.mean():,.1f} +- {scores.std():,.1f} | "
            f"{scores.max():,.0f} | {above}/{len(scores)} | {seeds[0]}-{seeds[-1]} | "
            f"{cell['total_s'] / 60:.1f} min |"
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("runs", nargs="+", type=Path, help="swinplus-table4 output folders")
    args = parser.parse_args()
    print(
        "| row | run | flags (beyond `--policy.backbone`) | training seed | held-out | last loss (Eq. 6) / "
        "training acc. | score | best | above random | game seeds | cell time |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for run in args.runs:
        for row in cell_rows(run):
            print(row)


if __name__ == "__main__":
    main()
