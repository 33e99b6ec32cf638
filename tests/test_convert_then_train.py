"""A dataset converted by `agc-to-lerobot` trains with `lerobot-train --policy.type=swinplus`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from agc_fixtures import make_agc_root
from test_swinplus_train import run_cli


@pytest.mark.slow
@pytest.mark.parametrize("dialect", ["v1", "v2"])
def test_converted_agc_fixture_trains(dialect: str, tmp_path: Path) -> None:
    root = make_agc_root(tmp_path / "agc", n_traj=2, n_frames=30, dialect=dialect)
    dataset = tmp_path / "dataset"
    run_cli(["agc-to-lerobot", str(root), "--game", "mspacman", "--output", str(dataset)], tmp_path)
    out = tmp_path / "run"
    log = run_cli(
        [
            "lerobot-train",
            "--policy.type=swinplus",
            "--dataset.repo_id=local/agc_mspacman",
            f"--dataset.root={dataset}",
            "--policy.device=cpu",
            f"--output_dir={out}",
            "--steps=2",
            "--batch_size=4",
            "--num_workers=0",
            "--log_freq=1",
        ],
        tmp_path,
    )
    assert "loss_h0:" in log
    config = json.loads((out / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    assert config["action_names"] == ["UP", "RIGHT", "LEFT", "DOWN"]
