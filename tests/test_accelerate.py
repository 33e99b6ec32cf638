"""`swinplus` under LeRobot's data-parallel path: `accelerate launch` with 2 CPU processes."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from lerobot_fixtures import run_cli

BIN = Path(sys.executable).parent


@pytest.mark.slow
def test_two_process_data_parallel_training(mspacman_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    log = run_cli(
        [
            "accelerate",
            "launch",
            "--multi_gpu",
            "--num_processes=2",
            "--num_machines=1",
            "--mixed_precision=no",
            "--dynamo_backend=no",
            str(BIN / "lerobot-train"),
            "--policy.type=swinplus",
            "--dataset.repo_id=local/mspacman",
            f"--dataset.root={mspacman_dataset}",
            "--policy.device=cpu",
            f"--output_dir={out}",
            "--steps=3",
            "--batch_size=2",
            "--num_workers=0",
            "--log_freq=1",
            "--save_freq=3",
        ],
        tmp_path,
        {"OMP_NUM_THREADS": "1"},
    )
    assert "Effective batch size: 2 x 2 = 4" in log
    # lerobot wraps the model with find_unused_parameters=True; DDP then searches the graph every
    # step and warns when it found no unused parameter: every one of ours takes part.
    assert "did not find any unused parameters" in log, log[-3000:]
    assert (out / "checkpoints" / "000003" / "pretrained_model" / "model.safetensors").is_file()
    assert "loss_h0:" in log
