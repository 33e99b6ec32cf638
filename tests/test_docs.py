"""The scores the docs state are those of the committed job reports: README's and docs/main_job.md's
figures must follow docs/main_job_report.md and docs/main_job_long_report.md when a new run replaces
them."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def report_score(report: Path) -> tuple[float, float, int, int]:
    """(mean, std, min, max) of the policy's row in a job report's game-score table."""
    row = re.search(
        r"^\| swinplus \| 30 \| ([\d.]+) \| ([\d.]+) \| (\d+) \| (\d+) \|$", report.read_text(), re.M
    )
    assert row, f"{report.name} has no swinplus row of 30 games"
    return float(row[1]), float(row[2]), int(row[3]), int(row[4])


@pytest.mark.parametrize("report", ["main_job_report.md", "main_job_long_report.md"])
def test_readme_and_main_job_state_the_reports_scores(report: str) -> None:
    mean, std, lo, hi = report_score(ROOT / "docs" / report)
    readme = (ROOT / "README.md").read_text()
    assert f"{mean:,.0f} mean over" in readme, f"README does not state {report}'s mean {mean:,.0f}"
    stated = f"{mean:,.1f} +- {std:,.1f}"
    main_job = (ROOT / "docs" / "main_job.md").read_text()
    assert stated in main_job, f"docs/main_job.md does not state {report}'s {stated}"
    assert f"{lo:,}-{hi:,}" in main_job or f"best {hi:,}" in main_job, f"{report}'s range {lo:,}-{hi:,}"


@pytest.mark.parametrize("game", ["spaceinvaders", "qbert", "pinball"])
def test_games_md_states_each_games_report(game: str) -> None:
    mean, std, lo, hi = report_score(ROOT / "docs" / "games" / f"{game}_report.md")
    games = (ROOT / "docs" / "games.md").read_text()
    assert f"{mean:,.1f} +- {std:,.1f}" in games, (
        f"docs/games.md does not state {game}'s {mean:,.1f} +- {std:,.1f}"
    )
    assert f"{lo:,}-{hi:,}" in games, f"docs/games.md does not state {game}'s range {lo:,}-{hi:,}"
