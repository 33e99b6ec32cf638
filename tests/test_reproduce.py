"""`swinplus-table4`: the Table 4 summary, the claim checks, the reference rows, resuming and stopping."""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from stop_fixtures import assert_no_training_left, sigterm_once_training

from lerobot_swinplus.jobs.table4 import cells as table4_cells
from lerobot_swinplus.jobs.table4 import claims, cli, results
from lerobot_swinplus.jobs.table4 import references as table4_references


def cell(backbone: str, seed: int, acc: float, scores: list[float]) -> dict:
    """A finished cell as swinplus-table4 keeps it; training seed i plays the i-th block of game seeds."""
    return {
        "backbone": backbone,
        "seed": seed,
        "heldout": acc,
        "scores": scores,
        "game_seeds": [1000 + 10 * (seed - 1) + i for i in range(len(scores))],
        "checkpoint": "c",
        "curves": [],
    }


def table(accs: dict[str, list[float]], means: dict[str, float], noise: float) -> list[dict]:
    """Three training seeds x 10 games per backbone: `means[b]` plus the same game-seed pattern for
    every backbone (so paired differences cancel it) plus `noise` that differs per backbone."""
    rng = np.random.default_rng(0)
    pattern = rng.normal(0, 100, size=30)
    cells = []
    for b in table4_cells.BACKBONES:
        jitter = rng.normal(0, noise, size=30)
        for i in range(3):
            block = slice(10 * i, 10 * i + 10)
            cells.append(cell(b, i + 1, accs[b][i], list(means[b] + pattern[block] + jitter[block])))
    return cells


PAPER_ACCS = {
    "swinplus": [0.85, 0.86, 0.87],
    "swin": [0.97, 0.98, 0.99],
    "vit": [0.94, 0.95, 0.96],
    "dt": [0.23, 0.24, 0.25],
}
PAPER_MEANS = {"swinplus": 286.0, "swin": 60.0, "vit": 227.0, "dt": 251.0}


def verdicts(cells: list[dict]) -> list[str]:
    summary = {b: claims.summarise(cells, b) for b in table4_cells.BACKBONES}
    return [line.split("**")[1] for line in claims.comparisons(summary, cells)]


def test_summary_is_over_seeds() -> None:
    cells = [cell("vit", 1, 0.5, [100, 300]), cell("vit", 2, 0.7, [50, 50])]
    s = claims.summarise(cells, "vit")
    assert s["acc_mean"] == pytest.approx(0.6) and s["acc_std"] == pytest.approx(0.1)
    assert s["best"] == 300 and s["seed_means"] == [200, 50]
    assert s["avg_mean"] == pytest.approx(125) and s["avg_std"] == pytest.approx(75) and s["episodes"] == 4


def test_paired_difference_is_over_training_seeds_each_paired_by_game() -> None:
    cells = [cell("swin", 1, 0.5, [100, 300, 200]), cell("vit", 1, 0.4, [90, 280, 160])]
    cells += [cell("swin", 2, 0.6, [50, 50]), cell("vit", 2, 0.3, [50, 10])]
    # Seed 2 plays games 1010-1011 against seed 1's 1000-1002: each seed is paired within itself.
    d, se, seeds, games = claims.paired_score_difference(cells, "swin", "vit")
    per_seed = [70 / 3, 20.0]
    assert (seeds, games) == (2, 5) and d == pytest.approx(np.mean(per_seed))
    assert se == pytest.approx(np.std(per_seed, ddof=1) / np.sqrt(2))
    d, se, seeds = claims.accuracy_difference(cells, "swin", "vit")
    assert seeds == 2 and d == pytest.approx(0.2) and se == pytest.approx(0.1)
    # One training seed: a difference, but no error over seeds, so nothing is called.
    d, se, seeds, games = claims.paired_score_difference(cells[:2], "swin", "vit")
    assert (seeds, games) == (1, 3) and np.isnan(se) and claims.verdict(d, se) == claims.UNSEPARATED


def test_claims_follow_the_figures() -> None:
    assert verdicts(table(PAPER_ACCS, PAPER_MEANS, noise=5)) == ["agrees"] * 5
    # Swin above Swin+ beyond the noise: the two average-score claims fail, the rest still hold.
    means = {**PAPER_MEANS, "swin": 400.0}
    assert verdicts(table(PAPER_ACCS, means, noise=5)) == ["agrees", "agrees"] + ["does not agree"] * 3


def test_differences_inside_the_noise_and_ties_are_not_called() -> None:
    # Swin+ 10 points above the others per game with 300 points of per-game noise: not separated.
    near = {b: 250.0 for b in table4_cells.BACKBONES} | {"swinplus": 260.0}
    lines = verdicts(table(PAPER_ACCS, near, noise=300))
    assert lines[2] == "not separated" and lines[3] == "not separated"
    tied = [cell(b, i, 0.4, [60.0] * 10) for b in table4_cells.BACKBONES for i in (1, 2, 3)]
    assert verdicts(tied) == ["not separated"] * 5


def test_backbones_that_never_change_score_are_named() -> None:
    cells = table(PAPER_ACCS, PAPER_MEANS, noise=5)
    for c in cells:
        if c["backbone"] in ("vit", "dt"):
            c["scores"] = [60.0] * len(c["scores"])
        c["curves"] = [{"step": 1, "loss_h0": 1.2, "loss_h1": 1.4}]
    (text,) = [line for line in results._stuck_backbones(cells) if line]
    assert text.startswith("`vit`, `dt` scored exactly 60 in every game of every seed")
    assert "swinplus 1.30, swin 1.30, vit 1.30, dt 1.30" in text
    assert results._stuck_backbones(table(PAPER_ACCS, PAPER_MEANS, noise=5)) == []


def test_expert_reference_taken_from_a_main_job_report(tmp_path: Path) -> None:
    report = tmp_path / "report.json"
    report.write_text(json.dumps({"per_episode": {"seeds": [1000, 1001, 1002], "expert": [5.0, 6.0, 7.0]}}))
    assert table4_references.reference_expert(report, [1001, 1002]) == [6.0, 7.0]
    with pytest.raises(ValueError, match=r"no expert score for seed\(s\) \[1003\]"):
        table4_references.reference_expert(report, [1002, 1003])


def results_info(cells: list[dict], random: float = 50.0) -> dict:
    """What swinplus-table4 keeps in results.json around its cells; the random agent scores `random`
    on every game seed the cells played (in sorted seed order, as the table plays them)."""
    played = sorted({g for c in cells for g in c["game_seeds"]})
    return {
        "command": "swinplus-table4",
        "machine": "m",
        "wall_s": 60,
        "dataset": "d",
        "frames": 10,
        "episodes": 4,
        "heldout_episodes": [3],
        "steps": 5,
        "batch_size": 16,
        "epochs": 1.0,
        "seeds": [1, 2, 3],
        "protocol": "p",
        "episodes_per_ckpt": 2,
        "cells": cells,
        "reference": {n: {"n": 2, "max": 9, "mean": 5, "std": 1} for n in ("random", "expert")},
        "reference_scores": {"random": [random] * len(played), "expert": [9.0] * len(played)},
    }


def test_a_row_plays_when_every_checkpoint_beats_random_on_28_of_30_games(tmp_path: Path) -> None:
    cells = [cell(b, s, 0.4, [100.0] * 30) for b in table4_cells.BACKBONES for s in (1, 2, 3)]
    swin2 = next(c for c in cells if (c["backbone"], c["seed"]) == ("swin", 2))
    swin2["scores"][:3] = [50.0, 40.0, 60.0]  # below, below, above the random agent's 50 on those seeds
    info = results_info(cells)
    assert results.above_random(info, "swin") == [(30, 30), (28, 30), (30, 30)]
    swin2["scores"][2] = 50.0  # a tie is not above: 27 of 30
    assert results.above_random(info, "swin")[1] == (27, 30)
    results.render(info, tmp_path, None)
    rows = {line.split(" | ")[0]: line for line in (tmp_path / "results.md").read_text().splitlines()}
    assert "| 27 of 30 (does not play) |" in rows[f"| {results.LABELS['swin']}"]
    assert "| 30 of 30 |" in rows[f"| {results.LABELS['vit']}"]


def test_results_page_has_the_table4_layout(tmp_path: Path) -> None:
    cells = [cell(b, s, 0.4, [60.0, 60.0]) for b in table4_cells.BACKBONES for s in (1, 2, 3)]
    info = results_info(cells)
    results.render(info, tmp_path, None)
    text = (tmp_path / "results.md").read_text()
    for b in table4_cells.BACKBONES:
        assert results.LABELS[b] in text
    assert "| 86.4 % | 1700 | 286 |" in text  # the paper's row beside ours
    assert "random agent (reference" in text and "expert agent (reference" in text
    assert "scored exactly 60 in every episode" in text  # ties are called ties
    assert (tmp_path / "plots" / "curves.png").is_file() and (tmp_path / "plots" / "scores.png").is_file()
    assert "sweep picked" not in text  # cells without the swept flags are not described with them


def test_results_page_names_the_swept_flags_when_the_cells_had_them(tmp_path: Path) -> None:
    cells = [cell(b, s, 0.4, [60.0, 70.0]) for b in table4_cells.BACKBONES for s in (1, 2, 3)]
    for c in cells:
        c["policy_args"] = list(table4_cells.policy_args("playing", c["backbone"]))
    info = {**results_info(cells), "policy_recipe": "playing"}
    results.render(info, tmp_path, None)
    text = (tmp_path / "results.md").read_text()
    assert "with the flags each backbone's sweep picked" in text
    assert "vit: `--policy.backbone=vit" in text and "--policy.optimizer_lr=0.0001`" in text


def test_results_page_repeats_the_sweep_table_of_backbones_md(tmp_path: Path) -> None:
    cells = [cell(b, s, 0.4, [60.0, 70.0]) for b in table4_cells.ROWS for s in (1, 2, 3)]
    for c in cells:
        c["policy_args"] = list(table4_cells.policy_args("playing", c["backbone"]))
    info = {**results_info(cells), "policy_recipe": "playing"}
    docs = tmp_path / "docs"
    docs.mkdir()
    sweep = "| row | score |\n|---|---|\n| `vit` | 1,571.0 |"
    (docs / "backbones.md").write_text(
        f"before\n{results.SWEEP_MARKERS[0]}\n{sweep}\n{results.SWEEP_MARKERS[1]}\nafter\n"
    )
    results.render(info, tmp_path, docs)
    text = (docs / "results.md").read_text()
    section = text[text.index("## Each backbone's recipe and its sweep") : text.index("## Plots")]
    assert sweep in section and "before" not in section and "after" not in section
    assert "- `dt`: `--policy.dt_action_dropout=1.0` `--policy.optimizer_lr=0.001`" in section
    assert "- `swinplus-noshift`: `--policy.optimizer_lr=0.001` `--policy.shift_size=0`" in section
    (docs / "backbones.md").write_text("no markers\n")
    results.render(info, tmp_path, docs)
    assert "which this install lacks" in (docs / "results.md").read_text()


def test_repeat_fraction_counts_within_episodes(mspacman_dataset: Path) -> None:
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/mspacman", root=mspacman_dataset)
    a = [int(ds.hf_dataset[i]["action"]) for i in range(len(ds))]
    e = [int(ds.hf_dataset[i]["episode_index"]) for i in range(len(ds))]
    pairs = [(a[i], a[i - 1]) for i in range(1, len(a)) if e[i] == e[i - 1] and e[i] in (0, 1)]
    expected = sum(x == y for x, y in pairs) / len(pairs)
    assert table4_cells.repeat_fraction(mspacman_dataset, [0, 1]) == pytest.approx(expected)


def _number(text: str) -> int | float | str:
    """A flag's value as lerobot-train's parser reads it for a numeric field: "2" -> 2, "1e-4" -> 1e-4."""
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def test_cells_train_with_the_playing_flags_each_backbone_accepts() -> None:
    from lerobot_swinplus.policy.configuration_swinplus import SwinPlusConfig

    for backbone in table4_cells.BACKBONES:
        args = table4_cells.policy_args("playing", backbone)
        assert args[0] == f"--policy.backbone={backbone}" and "--policy.dropout=0.1" in args
        # Every flag must be one the config takes for that backbone.
        fields = dict(a.removeprefix("--policy.").split("=", 1) for a in args)
        fields = {k: _number(v) for k, v in fields.items()}
        SwinPlusConfig(**fields)
    for backbone in table4_cells.BACKBONES:
        assert "--policy.token_norm=none" in table4_cells.policy_args("playing", backbone)
    assert "--policy.n_obs_steps=2" in table4_cells.policy_args("playing", "vit")
    assert not any("n_obs_steps" in a for a in table4_cells.policy_args("playing", "dt"))
    # Each backbone's sweep (SWEPT) comes after the recipe, so it wins over the playing flags.
    for backbone, swept in table4_cells.SWEPT.items():
        assert table4_cells.policy_args("playing", backbone)[-len(swept) :] == swept
    assert "--policy.dt_action_dropout=1.0" in table4_cells.policy_args("playing", "dt")
    assert table4_cells.policy_args("paper", "vit") == ("--policy.backbone=vit",)


def test_each_backbone_plays_every_game_seed_once_over_its_training_seeds() -> None:
    blocks = [table4_cells.cell_game_seeds(1000, 10, i, "spread") for i in range(3)]
    assert sorted(g for b in blocks for g in b) == list(range(1000, 1030))
    assert blocks[1] == list(range(1010, 1020))
    assert table4_cells.cell_game_seeds(1000, 10, 2, "same") == list(range(1000, 1010))
    with pytest.raises(ValueError, match="game_seeds"):
        table4_cells.cell_game_seeds(1000, 10, 0, "mixed")


def test_cells_go_seed_by_seed_longest_first_and_every_cell_runs_once() -> None:
    jobs = table4_cells.job_order(["swinplus", "swin", "vit", "dt"], [1, 2, 3])
    assert sorted(jobs) == sorted((b, s) for b in ("swinplus", "swin", "vit", "dt") for s in (1, 2, 3))
    assert [s for _, s in jobs] == [1] * 4 + [2] * 4 + [3] * 4
    minutes = [table4_cells.CELL_MINUTES[b] for b, s in jobs if s == 2]
    assert minutes == sorted(minutes, reverse=True)  # the longest first within a seed


def test_an_interrupted_table_resumes_from_its_finished_cells(mspacman_dataset: Path, tmp_path: Path) -> None:
    """A finished cell is kept (not trained again), a cell without `cell.json` is redone, and a
    resume with another budget is refused, naming the flag."""
    out = tmp_path / "t4"

    def table4(steps: int = 2, row_flags: bool = True) -> list[str]:
        return [
            *("--dataset.root", str(mspacman_dataset), "--output", str(out), "--backbones", "swinplus"),
            *("--seeds", "1", "--steps", str(steps), "--batch-size", "4", "--eval-episodes", "1"),
            *("--max-episode-steps", "20", "--jobs", "1", "--docs", str(tmp_path / "docs")),
            *(("--row-flags", "swinplus=--policy.optimizer_lr=0.002") if row_flags else ()),
        ]

    argv = table4()
    cli.main(argv)
    run_dir = out / "swinplus" / "seed1"
    cell_file = run_dir / table4_cells.CELL_FILE
    weights = run_dir / "train" / "checkpoints" / "last" / "pretrained_model" / "model.safetensors"
    cell = json.loads(cell_file.read_text())
    # --row-flags come after the recipe's flags, so they win (draccus keeps a repeated flag's last value).
    assert cell["policy_args"] == [
        *table4_cells.policy_args("playing", "swinplus"),
        "--policy.optimizer_lr=0.002",
    ]
    assert cell["game_seeds"] == [1000] and len(cell["scores"]) == 1
    # The env logged the game, so the cell says what ended its lives: none in 20 decisions, cut there.
    assert cell["life_ends"]["games"] == 1 and cell["life_ends"]["lives_lost"] == 0
    assert cell["life_ends"]["games_to_the_step_limit"] == 1
    assert cell["dataset"] == table4_cells.dataset_fingerprint(mspacman_dataset)
    stamp = weights.stat().st_mtime_ns

    cli.main([*argv, "--resume"])
    assert weights.stat().st_mtime_ns == stamp  # kept, not retrained

    with pytest.raises(SystemExit, match=r"--steps \(was 2, now 3\)"):
        cli.main([*table4(steps=3), "--resume"])
    with pytest.raises(SystemExit, match=r"--row-flags \(was"):
        cli.main([*table4(row_flags=False), "--resume"])

    cell_file.unlink()  # as if interrupted after training: the cell is done again
    cli.main([*argv, "--resume"])
    assert cell_file.is_file() and weights.stat().st_mtime_ns != stamp
    with pytest.raises(SystemExit, match="not empty"):
        cli.main(argv)

    # A fresh clone: no run folder, the records committed under --docs. The cell is continued from
    # them, not trained again (there is no checkpoint to find), and the flags are still compared.
    kept = json.loads(cell_file.read_text())
    shutil.rmtree(out)
    with pytest.raises(SystemExit, match=r"--steps \(was 2, now 3\)"):
        cli.main([*table4(steps=3), "--resume"])
    assert not out.exists()  # refused before anything was copied
    cli.main([*argv, "--resume"])
    assert json.loads(cell_file.read_text()) == kept and not weights.exists()
    # A kept cell whose flags are not what this code trains with is refused, naming it.
    cell_file.write_text(json.dumps({**kept, "policy_args": ["--policy.backbone=swin"]}))
    with pytest.raises(SystemExit, match=r"swinplus seed 1 trained with \['--policy.backbone=swin'\]"):
        cli.main([*argv, "--resume"])
    # So is one trained on other data (a fresh clone makes the dataset again); a record from before
    # the fingerprint, without one, is kept on its flags.
    cell_file.write_text(json.dumps({**kept, "dataset": "0" * 16}))
    with pytest.raises(
        SystemExit, match="swinplus seed 1 trained on a dataset with fingerprint 0000000000000000"
    ):
        cli.main([*argv, "--resume"])
    cell_file.write_text(json.dumps({k: v for k, v in kept.items() if k != "dataset"}))
    cli.main([*argv, "--resume"])
    records = tmp_path / "docs" / table4_cells.RECORDS
    assert sorted(p.relative_to(records).as_posix() for p in records.rglob("*.json")) == [
        "references.json",
        "swinplus/seed1/cell.json",
        "table4.json",
    ]


@pytest.mark.slow
def test_sigterm_stops_every_cell_and_starts_no_other(mspacman_dataset: Path, tmp_path: Path) -> None:
    """SIGTERM while two cells train side by side: swinplus-table4 exits 130 with the resume command,
    no lerobot-train of the run is left behind, the queued third cell never starts and no interrupted
    cell is written as finished."""
    out = tmp_path / "t4"
    flags = [
        *("--dataset.root", str(mspacman_dataset), "--output", str(out), "--backbones", "swinplus"),
        # Enough steps that both cells are still training when SIGTERM comes.
        *("--seeds", "1,2,3", "--steps", "2000", "--batch-size", "4", "--eval-episodes", "1"),
        *("--max-episode-steps", "20", "--jobs", "2"),
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    cmd = [str(Path(sys.executable).parent / "swinplus-table4"), *flags]
    logs = [out / "swinplus" / f"seed{s}" / "logs" / "train.log" for s in (1, 2)]
    rc, stdout, stderr = sigterm_once_training(cmd, logs, env)
    assert rc == 130, stdout[-2000:] + stderr[-2000:]
    assert f"continue with\n  swinplus-table4 {' '.join(flags)} --resume" in stderr
    assert_no_training_left(out)
    assert not (out / "swinplus" / "seed3" / "logs" / "train.log").exists()
    assert not list(out.glob(f"swinplus/seed*/{table4_cells.CELL_FILE}"))


def test_every_input_is_checked_before_the_output_is_touched(mspacman_dataset: Path, tmp_path: Path) -> None:
    """A typo ends the run at once, with one line naming the flag, and `--overwrite` has not yet
    deleted the previous table; a wrong reference report is found before any cell trains."""
    out = tmp_path / "t4"
    out.mkdir()
    (out / "results.md").write_text("the previous table\n")
    report = tmp_path / "report.json"
    report.write_text(json.dumps({"per_episode": {"seeds": [1000, 1001], "expert": [5.0, 6.0]}}))
    base = ["--output", str(out), "--overwrite", "--backbones", "swinplus", "--seeds", "1", "--steps", "2"]
    data = ["--dataset.root", str(mspacman_dataset)]
    for argv, said in (
        (["--dataset.root", str(tmp_path / "nodata"), *base], "nodata is not a LeRobot dataset"),
        (["--agc-root", str(tmp_path / "noagc"), *base], "noagc is not an AGC release"),
        ([*data, *base, "--reference-report", str(tmp_path / "typo.json")], "--reference-report"),
        ([*data, *base, "--reference-report", str(report)], r"no expert score for seed\(s\) \[1002,"),
        ([*data, *base[:-4], "--seeds", "1,x", "--steps", "2"], "--seeds must be integers"),
        ([*data, *base, "--backbones", "swinplus,resnet"], r"unknown backbone\(s\) \['resnet'\]"),
        ([*data, *base, "--resume"], "--resume and --overwrite exclude each other"),
        ([*data, *base, "--row-flags", "vit=--policy.optimizer_lr=0.001"], "ROW one of --backbones"),
        ([*data, *base, "--row-flags", "swinplus=lr=0.001"], "each flag must be --policy.NAME=VALUE"),
    ):
        with pytest.raises(SystemExit, match=said):
            cli.main(argv)
        assert sorted(p.name for p in out.iterdir()) == ["results.md"], argv
    with pytest.raises(SystemExit, match="results.json does not exist"):
        cli.main(["--output", str(tmp_path / "empty"), "--render-only"])


def test_the_shift_off_row_is_optional_and_decided_when_it_ran(tmp_path: Path) -> None:
    """`--backbones ...,swinplus-noshift` adds Swin+ with `--policy.shift_size=0` (same backbone, same
    playing flags) as a fifth row with its own claim; without it the paper's four still make the page."""
    assert table4_cells.policy_args("playing", "swinplus-noshift") == (
        *table4_cells.policy_args("playing", "swinplus"),
        "--policy.shift_size=0",
    )
    accs = {**PAPER_ACCS, "swinplus-noshift": [0.86, 0.87, 0.88]}
    rng = np.random.default_rng(1)
    cells = table(PAPER_ACCS, PAPER_MEANS, noise=5)
    # The same game seeds as Swin+'s, 200 points lower per game: the shifts' effect, clearly separated.
    swinplus = [c for c in cells if c["backbone"] == "swinplus"]
    cells += [
        cell(
            "swinplus-noshift",
            c["seed"],
            accs["swinplus-noshift"][c["seed"] - 1],
            [s - 200 + rng.normal(0, 5) for s in c["scores"]],
        )
        for c in swinplus
    ]
    summary = {b: claims.summarise(cells, b) for b in table4_cells.ROWS}
    (shifts,) = [line for line in claims.comparisons(summary, cells) if "shifts act as augmentation" in line]
    assert "**agrees**" in shifts and "Swin+ - Swin+ (shifts off) +200" in shifts
    without = [c for c in cells if c["backbone"] != "swinplus-noshift"]
    summary4 = {b: claims.summarise(without, b) for b in table4_cells.BACKBONES}
    assert not any("shifts act" in line for line in claims.comparisons(summary4, without))
    results.render(results_info(cells), tmp_path, None)
    text = (tmp_path / "results.md").read_text()
    assert f"| {results.LABELS['swinplus-noshift']} |" in text and "| - | - | - |" in text
    assert "- swinplus-noshift: seed 1:" in text and "shifts act as augmentation" in text


def test_read_cells_takes_the_row_of_a_run_in_seed_order(tmp_path: Path) -> None:
    """`RUN[:ROW]`, as swinplus-compare reads it (tests/test_compare.py): row `swinplus`
    unless named, every seed folder's cell, and an exit that names the tool when the row has none."""
    for row, seed in [("swinplus", 2), ("swinplus", 1), ("vit", 1)]:
        (tmp_path / row / f"seed{seed}").mkdir(parents=True)
        (tmp_path / row / f"seed{seed}" / "cell.json").write_text(json.dumps(cell(row, seed, 0.5, [1.0])))
    run_dir, row, cells = table4_cells.read_cells(str(tmp_path), "tool")
    assert (run_dir, row, [c["seed"] for c in cells]) == (tmp_path, "swinplus", [1, 2])
    assert [c["backbone"] for c in table4_cells.read_cells(f"{tmp_path}:vit", "tool")[2]] == ["vit"]
    with pytest.raises(SystemExit, match="tool: .*holds no swin/seed"):
        table4_cells.read_cells(f"{tmp_path}:swin", "tool")
