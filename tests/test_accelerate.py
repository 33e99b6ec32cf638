"""`swinplus` under LeRobot's data-parallel path: `accelerate launch` with 2 CPU processes."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from lerobot_fixtures import run_cli

from lerobot_swinplus.jobs.commands import accelerate_launch

BIN = Path(sys.executable).parent


@pytest.mark.slow
def test_two_process_data_parallel_training(mspacman_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    log = run_cli(
        [
            *accelerate_launch(2),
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


def _train(dataset: Path, out: Path, cwd: Path, processes: int, batch_size: int) -> str:
    return run_cli(
        [
            *accelerate_launch(processes),
            str(BIN / "lerobot-train"),
            "--policy.type=swinplus",
            # No dropout: the two processes start from the same seed, so their masks would differ
            # from one process's over the whole batch; everything else is a function of the batch.
            "--policy.dropout=0.0",
            "--dataset.repo_id=local/mspacman",
            f"--dataset.root={dataset}",
            "--policy.device=cpu",
            f"--output_dir={out}",
            "--steps=2",
            f"--batch_size={batch_size}",
            "--num_workers=0",
            "--log_freq=1",
            "--save_freq=1",
            "--seed=7",
        ],
        cwd,
        {"OMP_NUM_THREADS": "1"},
    )


@pytest.mark.slow
def test_two_processes_of_half_the_batch_train_as_one_process(mspacman_dataset: Path, tmp_path: Path) -> None:
    """The data-parallel path of `bench_train_paths` (`new_ddp8`) against one process: lerobot's
    sampler draws one permutation in every process and accelerate deals its batches of 1 out in turn,
    so a step of 2 processes x 1 sample sees the samples of one process's step of 2, and DDP's mean of
    the two gradients is the gradient of the whole batch."""
    import torch
    from safetensors.torch import load_file

    _train(mspacman_dataset, tmp_path / "one", tmp_path, processes=1, batch_size=2)
    log = _train(mspacman_dataset, tmp_path / "two", tmp_path, processes=2, batch_size=1)
    assert "Effective batch size: 1 x 2 = 2" in log

    def weights(run: str, step: int) -> torch.Tensor:
        path = tmp_path / run / "checkpoints" / f"{step:06d}" / "pretrained_model" / "model.safetensors"
        return torch.cat([t.flatten() for _, t in sorted(load_file(path).items())])

    # Measured against the second step's own update (norm 0.53): the same command at 2 x 2 samples,
    # other batches, ended 1.52 away; these runs 9.7e-5 (the order in which the gradient is summed).
    update = (weights("one", 2) - weights("one", 1)).norm()
    apart = (weights("one", 2) - weights("two", 2)).norm()
    assert apart < 1e-2 * update, (apart, update)


def _alive(pid: int) -> bool:
    """Whether `pid` runs (a zombie, killed and waiting for its reaper, does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_timed_out_command_leaves_no_child_behind(tmp_path: Path) -> None:
    # A stand-in for a launcher whose rank waits forever for its peer: the child outlives the
    # timeout, and run_cli must take it down with the launcher.
    script = (
        "import subprocess, sys, time\n"
        "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])\n"
        "open('child.pid', 'w').write(str(child.pid))\n"
        "time.sleep(120)\n"
    )
    with pytest.raises(subprocess.TimeoutExpired):
        run_cli(["python", "-c", script], tmp_path, timeout=5)
    pid = int((tmp_path / "child.pid").read_text())
    deadline = time.monotonic() + 10
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(pid), f"the launcher's child {pid} outlived run_cli"
