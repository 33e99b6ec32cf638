"""`swinplus-compare` (`lerobot_swinplus.jobs.table4.compare`): two Table 4 runs' cells paired by training
seed and by game, read from run folders as `swinplus-table4` writes them."""

from __future__ import annotations

import json
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from lerobot_swinplus.jobs.table4 import compare


def cell(seed: int, heldout: float, scores: list[float], game_seeds: list[int], **extra) -> dict:
    """A finished cell as swinplus-table4 keeps it in `<run>/<row>/seed<S>/cell.json`."""
    return {
        "backbone": "swinplus",
        "seed": seed,
        "heldout": heldout,
        "scores": scores,
        "game_seeds": game_seeds,
        "checkpoint": "c",
        "curves": [],
        **extra,
    }


def write_run(run: Path, row: str, cells: list[dict]) -> None:
    for c in cells:
        folder = run / row / f"seed{c['seed']}"
        folder.mkdir(parents=True)
        (folder / "cell.json").write_text(json.dumps(c))


def console_main():
    """The `main` that the installed `swinplus-compare` console script runs."""
    (entry,) = entry_points(group="console_scripts", name="swinplus-compare")
    assert entry.value == "lerobot_swinplus.jobs.table4.compare:main"
    return entry.load()


def ends(stalled: int, dithering: int, scoring: int) -> dict:
    lives = {"stalled": stalled, "dithering": dithering, "caught while scoring": scoring}
    return {"lives_lost": sum(lives.values()), "causes": {k: {"lives": v} for k, v in lives.items()}}


def test_the_console_script_prints_the_paired_difference_and_its_standard_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Paired by game seed within a training seed, then over training seeds. By hand:
    seed 1: games 1000, 1001 paired (1002 only the recipe played): (300-100 + 500-300) / 2 = +200;
    seed 2: (400-300 + 600-500) / 2 = +100; seed 3: the recipe only, unpaired. Mean +150, standard
    deviation sqrt(((200-150)^2 + (100-150)^2) / 1) = 70.71, standard error 70.71 / sqrt(2) = 50.0:
    3 standard errors, beyond claims.SEPARATION (2), so "recipe higher". Held-out accuracy: 0.72-0.60
    and 0.70-0.62, mean +10.0 points, standard error sqrt(2 * 0.02^2) / sqrt(2) = 2.0 points."""
    write_run(
        tmp_path / "lever",
        "swinplus",
        [
            cell(1, 0.72, [300.0, 500.0, 9000.0], [1000, 1001, 1002]),
            cell(2, 0.70, [400.0, 600.0], [1000, 1001]),
            cell(3, 0.99, [5000.0, 5000.0], [1000, 1001]),
        ],
    )
    write_run(
        tmp_path / "control",
        "swinplus",
        [cell(1, 0.60, [100.0, 300.0], [1000, 1001]), cell(2, 0.62, [300.0, 500.0], [1000, 1001])],
    )
    console_main()([f"{tmp_path / 'lever'}:swinplus", str(tmp_path / "control")])
    out = capsys.readouterr().out
    assert "| 1 | 3,266.7 (0.720) | 200.0 (0.600) | +3,066.7 |" in out  # the table: all of a cell's games
    assert "| 2 | 500.0 (0.700) | 400.0 (0.620) | +100.0 |" in out
    assert "| 3 |" not in out
    assert "**+150.0 ± 50.0** (recipe higher; ± one standard error over 2 training seeds, 4 games" in out
    assert "Held-out accuracy, recipe - control: +10.0 ± 2.0 percentage points." in out
    assert "what ended the life" not in out  # these cells keep no life ends


def test_an_unseparated_difference_names_the_smallest_detectable_one(tmp_path: Path) -> None:
    """+50 ± 50 is within claims.SEPARATION standard errors; DETECTABLE (2.84) x 50 = 142."""
    recipe = [
        cell(1, 0.5, [200.0], [1000], backbone="recipe"),
        cell(2, 0.5, [200.0], [1000], backbone="recipe"),
    ]
    control = [
        cell(1, 0.5, [100.0], [1000], backbone="control"),
        cell(2, 0.5, [200.0], [1000], backbone="control"),
    ]
    text = "\n".join(compare.report(recipe + control))
    assert "**+50.0 ± 50.0** (not separated, no difference beyond ±142 detectable;" in text


def test_the_life_ends_are_summed_over_the_paired_cells_only() -> None:
    """What ended the lives, over the seeds both sides ran (seed 3's recipe cell is left out); no
    table when a side's cell predates the field."""
    recipe = [
        cell(1, 0.7, [300.0, 500.0], [1000, 1001], backbone="recipe", life_ends=ends(1, 1, 4)),
        cell(2, 0.7, [400.0, 600.0], [1000, 1001], backbone="recipe", life_ends=ends(0, 2, 4)),
        cell(3, 0.7, [900.0, 900.0], [1000, 1001], backbone="recipe", life_ends=ends(6, 0, 0)),
    ]
    control = [
        cell(1, 0.6, [100.0, 300.0], [1000, 1001], backbone="control", life_ends=ends(4, 0, 2)),
        cell(2, 0.6, [300.0, 500.0], [1000, 1001], backbone="control", life_ends=ends(2, 2, 2)),
    ]
    lines = compare.report(recipe + control)
    assert "**+150.0 ± 50.0**" in "\n".join(lines)
    assert "| stalled | 1 (8%) | 6 (50%) |" in lines
    assert "| dithering | 3 (25%) | 2 (17%) |" in lines
    assert "| caught while scoring | 8 (67%) | 4 (33%) |" in lines
    del control[0]["life_ends"]
    assert not any(line.startswith("| stalled") for line in compare.report(recipe + control))


def test_a_missing_folder_or_row_is_a_clear_error(tmp_path: Path) -> None:
    write_run(tmp_path / "control", "swinplus", [cell(1, 0.6, [100.0], [1000])])
    missing = tmp_path / "no_such_run"
    with pytest.raises(SystemExit, match=f"swinplus-compare: .*no folder '{missing}'"):
        console_main()([f"{missing}:swinplus", str(tmp_path / "control")])
    with pytest.raises(SystemExit, match="swinplus-compare: .*holds no vit/seed\\*/cell.json"):
        console_main()([str(tmp_path / "control"), f"{tmp_path / 'control'}:vit"])


def test_sides_that_pair_nothing_are_an_error(tmp_path: Path) -> None:
    """No shared training seed; a shared training seed whose checkpoints played different games."""
    write_run(tmp_path / "a", "swinplus", [cell(1, 0.6, [100.0], [1000]), cell(2, 0.6, [100.0], [1000])])
    write_run(tmp_path / "b", "swinplus", [cell(3, 0.6, [100.0], [1000])])
    write_run(tmp_path / "c", "swinplus", [cell(1, 0.6, [100.0], [1000]), cell(2, 0.6, [100.0], [2000])])
    with pytest.raises(SystemExit, match="swinplus-compare: the two sides share no training seed"):
        compare.main([str(tmp_path / "a"), str(tmp_path / "b")])
    with pytest.raises(SystemExit, match=r"training seed\(s\) \[2\]: .*no common game seed"):
        compare.main([str(tmp_path / "a"), str(tmp_path / "c")])
