"""A dataset converted by `agc-to-lerobot` trains with `lerobot-train --policy.type=swinplus`."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from agc_fixtures import make_agc_root
from lerobot.datasets import LeRobotDatasetMetadata
from lerobot_fixtures import run_cli, train_command

from lerobot_swinplus import SwinPlusPolicy
from lerobot_swinplus.jobs.commands import parse_train_log


@pytest.mark.slow
@pytest.mark.parametrize("dialect", ["v1", "v2"])
def test_converted_agc_fixture_trains(dialect: str, tmp_path: Path) -> None:
    root = make_agc_root(tmp_path / "agc", n_traj=2, n_frames=30, dialect=dialect)
    dataset = tmp_path / "dataset"
    run_cli(["agc-to-lerobot", str(root), "--game", "mspacman", "--output", str(dataset)], tmp_path)
    out = tmp_path / "run"
    command = train_command(dataset, out, repo_id="local/agc_mspacman", log_freq=1, save_freq=None)
    log = run_cli(command, tmp_path)
    # Both steps ran and logged a finite loss and an accuracy.
    assert re.findall(r" step:(\d+) ", log) == ["1", "2"]
    rows = parse_train_log(log, log_freq=1)
    assert [r["step"] for r in rows] == [1.0, 2.0]
    for r in rows:
        assert all(math.isfinite(r[k]) and r[k] > 0 for k in ("loss", "loss_h0")), r
        assert all(0.0 <= r[k] <= 1.0 for k in ("acc", "acc_h0")), r
    # The checkpoint of step 2 is written and loads, its classes the dataset's action names in order.
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((ckpt / "train_config.json").read_text())["steps"] == 2
    assert (out / "checkpoints" / "000002" / "pretrained_model" / "model.safetensors").is_file()
    names = LeRobotDatasetMetadata("local/agc_mspacman", root=dataset).features["action"]["names"]
    policy = SwinPlusPolicy.from_pretrained(ckpt)
    assert list(policy.config.action_names) == list(names) == ["UP", "RIGHT", "LEFT", "DOWN"]
