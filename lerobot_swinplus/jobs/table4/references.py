"""Table 4's reference agents: the random agent and the expert on the table's game seeds, played (or
served by the baseline cache) beside the cells, or the expert's scores taken from a main-job report."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..commands import BASELINE_WORKERS, baseline_scores
from ..console import Stage
from ..games import GAMES


def reference_scores(
    args: argparse.Namespace, game_seeds: list[int], keep: Callable[[argparse.Namespace, str, dict], None]
) -> tuple[list[float], list[float]]:
    """The random agent's and the expert's scores on `game_seeds`, kept by `keep` in `references.json`
    (`cells.record`), so a resumed run does not play them again."""
    path = args.output / "references.json"
    if args.resume and path.is_file():
        kept = json.loads(path.read_text())
        return kept["random"], kept["expert"]
    expert_scores = reference_expert(args.reference_report, game_seeds)
    who = "the random agent" + (" and the expert" if expert_scores is None else "")
    what = (
        f"{who} on game seeds {game_seeds[0]}..{game_seeds[-1]} (from the baseline cache where it holds them)"
    )
    with Stage("reference agents", what) as stage:
        random_scores = baseline_scores(
            "random",
            game_seeds,
            GAMES[args.game].baseline_settings("random", args.max_episode_steps),
            progress=False,
        )
        if expert_scores is None:
            expert_scores = baseline_scores(
                "expert",
                game_seeds,
                GAMES[args.game].baseline_settings("expert", args.max_episode_steps),
                progress=False,
                workers=BASELINE_WORKERS,
            )
        stage.done(f"random {np.mean(random_scores):.0f}, expert {np.mean(expert_scores):.0f}")
    keep(args, path.name, {"random": random_scores, "expert": expert_scores})
    return random_scores, expert_scores


def reference_expert(report: Path | None, seeds: list[int]) -> list[float] | None:
    """The expert's scores on `seeds` from a main-job report played with the same protocol.

    Raises:
        ValueError: the report does not hold the expert's score for every seed (OSError, KeyError or
            a JSON error if it is not a readable report.json).
    """
    if report is None:
        return None
    per = json.loads(report.read_text())["per_episode"]
    by_seed = dict(zip(per["seeds"], per["expert"], strict=False))
    if not all(s in by_seed for s in seeds):
        missing = [s for s in seeds if s not in by_seed]
        raise ValueError(
            f"no expert score for seed(s) {missing} (it has seeds {min(by_seed)}..{max(by_seed)})"
        )
    return [float(by_seed[s]) for s in seeds]
