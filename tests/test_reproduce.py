"""`swinplus-table4`: the Table 4 summary, the claim checks and the reference rows (no training)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lerobot_swinplus import reproduce


def cell(backbone: str, seed: int, acc: float, scores: list[float]) -> dict:
    return {
        "backbone": backbone,
        "seed": seed,
        "heldout": acc,
        "scores": scores,
        "checkpoint": "c",
        "curves": [],
    }


def test_summary_is_over_seeds() -> None:
    cells = [cell("vit", 1, 0.5, [100, 300]), cell("vit", 2, 0.7, [50, 50])]
    s = reproduce.summarise(cells, "vit")
    assert s["acc_mean"] == pytest.approx(0.6) and s["acc_std"] == pytest.approx(0.1)
    assert s["best"] == 300 and s["seed_means"] == [200, 50]
    assert s["avg_mean"] == pytest.approx(125) and s["avg_std"] == pytest.approx(75) and s["episodes"] == 4


def test_claims_follow_the_figures() -> None:
    paper_like = {
        "swinplus": {"acc_mean": 0.86, "avg_mean": 286, "best": 1700},
        "swin": {"acc_mean": 0.98, "avg_mean": 60, "best": 780},
        "vit": {"acc_mean": 0.95, "avg_mean": 227, "best": 500},
        "dt": {"acc_mean": 0.24, "avg_mean": 251, "best": 680},
    }
    assert all("**agrees**" in line for line in reproduce.comparisons(paper_like))
    paper_like["swin"]["avg_mean"] = 300
    lines = reproduce.comparisons(paper_like)
    assert sum("does not agree" in line for line in lines) == 2  # highest average, and above Swin


def test_expert_reference_taken_from_a_main_job_report(tmp_path: Path) -> None:
    report = tmp_path / "report.json"
    report.write_text(json.dumps({"per_episode": {"seeds": [1000, 1001, 1002], "expert": [5.0, 6.0, 7.0]}}))
    assert reproduce._reference_expert(report, [1001, 1002]) == [6.0, 7.0]
    with pytest.raises(SystemExit, match="no expert scores"):
        reproduce._reference_expert(report, [1002, 1003])


def test_results_page_has_the_table4_layout(tmp_path: Path) -> None:
    cells = [cell(b, s, 0.4, [60.0, 60.0]) for b in reproduce.BACKBONES for s in (1, 2, 3)]
    info = {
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
        "reference_scores": {"random": [4.0, 6.0], "expert": [4.0, 6.0]},
    }
    reproduce.render(info, tmp_path, None)
    text = (tmp_path / "results.md").read_text()
    for b in reproduce.BACKBONES:
        assert reproduce.LABELS[b] in text
    assert "| 86.4 % | 1700 | 286 |" in text  # the paper's row beside ours
    assert "random agent (reference" in text and "expert agent (reference" in text
    assert "scored exactly 60 in every episode" in text  # ties are called ties
    assert (tmp_path / "plots" / "curves.png").is_file() and (tmp_path / "plots" / "scores.png").is_file()


def test_repeat_fraction_counts_within_episodes(mspacman_dataset: Path) -> None:
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/mspacman", root=mspacman_dataset)
    a = [int(ds.hf_dataset[i]["action"]) for i in range(len(ds))]
    e = [int(ds.hf_dataset[i]["episode_index"]) for i in range(len(ds))]
    pairs = [(a[i], a[i - 1]) for i in range(1, len(a)) if e[i] == e[i - 1] and e[i] in (0, 1)]
    expected = sum(x == y for x, y in pairs) / len(pairs)
    assert reproduce.repeat_fraction(mspacman_dataset, [0, 1]) == pytest.approx(expected)


def test_cells_train_with_the_playing_flags_each_backbone_accepts() -> None:
    from lerobot_swinplus.configuration_swinplus import SwinPlusConfig

    for backbone in reproduce.BACKBONES:
        args = reproduce.policy_args("playing", backbone)
        assert args[0] == f"--policy.backbone={backbone}" and "--policy.dropout=0.1" in args
        # Every flag must be one the config takes for that backbone (ViT / DT refuse token_norm=none).
        fields = dict(a.removeprefix("--policy.").split("=", 1) for a in args)
        fields = {k: int(v) if v.isdigit() else float(v) if k == "dropout" else v for k, v in fields.items()}
        SwinPlusConfig(**fields)
    assert "--policy.token_norm=none" in reproduce.policy_args("playing", "swin")
    assert "--policy.n_obs_steps=2" in reproduce.policy_args("playing", "vit")
    assert not any("n_obs_steps" in a for a in reproduce.policy_args("playing", "dt"))
    assert reproduce.policy_args("paper", "vit") == ("--policy.backbone=vit",)


def test_each_backbone_plays_every_game_seed_once_over_its_training_seeds() -> None:
    blocks = [reproduce.cell_game_seeds(1000, 10, i, "spread") for i in range(3)]
    assert sorted(g for b in blocks for g in b) == list(range(1000, 1030))
    assert blocks[1] == list(range(1010, 1020))
    assert reproduce.cell_game_seeds(1000, 10, 2, "same") == list(range(1000, 1010))
    with pytest.raises(ValueError, match="game_seeds"):
        reproduce.cell_game_seeds(1000, 10, 0, "mixed")


def test_an_interrupted_table_resumes_from_its_finished_cells(mspacman_dataset: Path, tmp_path: Path) -> None:
    """A finished cell is kept (not trained again), a cell without `cell.json` is redone, and a
    resume with another budget is refused, naming the flag."""
    out = tmp_path / "t4"

    def table4(steps: int = 2) -> list[str]:
        return [
            *("--dataset.root", str(mspacman_dataset), "--output", str(out), "--backbones", "swinplus"),
            *("--seeds", "1", "--steps", str(steps), "--batch-size", "4", "--eval-episodes", "1"),
            *("--max-episode-steps", "20", "--jobs", "1"),
        ]

    argv = table4()
    reproduce.main(argv)
    run_dir = out / "swinplus" / "seed1"
    cell_file = run_dir / reproduce.CELL_FILE
    weights = run_dir / "train" / "checkpoints" / "last" / "pretrained_model" / "model.safetensors"
    cell = json.loads(cell_file.read_text())
    assert cell["policy_args"] == list(reproduce.policy_args("playing", "swinplus"))
    assert cell["game_seeds"] == [1000] and len(cell["scores"]) == 1
    stamp = weights.stat().st_mtime_ns

    reproduce.main([*argv, "--resume"])
    assert weights.stat().st_mtime_ns == stamp  # kept, not retrained

    with pytest.raises(SystemExit, match=r"--steps \(was 2, now 3\)"):
        reproduce.main([*table4(steps=3), "--resume"])

    cell_file.unlink()  # as if interrupted after training: the cell is done again
    reproduce.main([*argv, "--resume"])
    assert cell_file.is_file() and weights.stat().st_mtime_ns != stamp
    with pytest.raises(SystemExit, match="not empty"):
        reproduce.main(argv)
