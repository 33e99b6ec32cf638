"""`swinplus` under LeRobot's data-parallel path: `accelerate launch` with 2 CPU processes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


@pytest.mark.slow
def test_two_process_data_parallel_training(mspacman_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [
        str(BIN / "accelerate"),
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
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, env=env, timeout=600)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-4000:]
    assert "Effective batch size: 2 x 2 = 4" in log
    # lerobot wraps the model with find_unused_parameters=True; DDP then searches the graph every
    # step and warns when it found no unused parameter: every one of ours takes part.
    assert "did not find any unused parameters" in log, log[-3000:]
    assert (out / "checkpoints" / "000003" / "pretrained_model" / "model.safetensors").is_file()
    assert "loss_h0:" in log
