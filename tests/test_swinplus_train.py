"""`lerobot-train --policy.type=swinplus` through its real entry point, then `--resume=true`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors
from lerobot_fixtures import run_cli, train_command

from lerobot_swinplus import SwinPlusPolicy


@pytest.mark.slow
def test_lerobot_train_and_resume(mspacman_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    # No policy flags but the device: no discover_packages_path, no push_to_hub, no repo_id.
    log = run_cli(train_command(mspacman_dataset, out, steps=3, log_freq=1, save_freq=3), tmp_path)
    assert "loss_h0:" in log and "acc_h5:" in log and " acc:" in log
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    names = {p.name for p in ckpt.iterdir()}
    assert {"config.json", "model.safetensors", "policy_preprocessor.json", "train_config.json"} <= names
    assert any("swinplus_preprocessor" in n and n.endswith(".safetensors") for n in names)
    assert json.loads((ckpt / "config.json").read_text())["action_names"] == ["UP", "RIGHT", "LEFT", "DOWN"]

    log = run_cli(
        ["lerobot-train", f"--config_path={ckpt / 'train_config.json'}", "--resume=true", "--steps=5"],
        tmp_path,
    )
    # It continues after step 3 instead of starting again: steps 4 and 5 run, step 3 is not saved again.
    assert "Checkpoint policy after step 5" in log and "after step 3" not in log
    last = out / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((last / "train_config.json").read_text())["steps"] == 5
    assert (out / "checkpoints" / "000005").is_dir()

    # The checkpoint alone (no dataset) plays a frame.
    policy = SwinPlusPolicy.from_pretrained(last).eval()
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(last))
    frame = LeRobotDataset("local/mspacman", root=mspacman_dataset)[0]["observation.image"]
    action = post(policy.select_action(pre({"observation.image": frame})))
    assert action.shape == (1, 1) and action.dtype == torch.int64
