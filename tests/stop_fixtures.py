"""Stopping a job while it trains: SIGTERM once its lerobot-train runs have started, and the check
that none of them outlives the job."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

# psutil comes with accelerate, a lerobot dependency.
import psutil


def sigterm_once_training(
    cmd: list[str], train_logs: list[Path], env: dict[str, str], timeout: float = 600.0
) -> tuple[int, str, str]:
    """Start `cmd`, wait until every log in `train_logs` shows its lerobot-train past start-up
    (LeRobot's "Creating dataset"), send SIGTERM and return (returncode, stdout, stderr). Fails if
    the job ends first or training has not started within `timeout` seconds."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)

    def started() -> bool:
        return all(log.exists() and "Creating dataset" in log.read_text() for log in train_logs)

    deadline = time.monotonic() + timeout
    while not started():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "training never started"
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    return proc.returncode, stdout, stderr


def assert_no_training_left(output_root: Path, grace: float = 20.0) -> None:
    """No process whose command line has `--output_dir=<output_root>...` (a lerobot-train of the job)
    is alive after `grace` seconds: a killed lerobot-train's forked loader worker ends on its own a
    moment later (its watchdog)."""

    def left() -> list[psutil.Process]:
        procs = psutil.process_iter(["cmdline"])
        return [q for q in procs if f"--output_dir={output_root}" in " ".join(q.info["cmdline"] or [])]

    deadline = time.monotonic() + grace
    while left() and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not left(), [q.info["cmdline"] for q in left()]
