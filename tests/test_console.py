"""The console lines of the jobs: a stage's start and end, live progress read from its log."""

from __future__ import annotations

import io
import threading
from pathlib import Path

import pytest

from lerobot_swinplus import console
from lerobot_swinplus.console import Stage, bar_progress, clock, train_progress

TRAIN_LOG = (
    "Training:  40%|####      | 920/2300 [03:50<05:45,  4.00step/s]"
    "INFO 2026-12-15 07:16:27 ot_train.py:641 step:920 smpl:15K ep:8 epch:0.26 loss:3.237 grdn:16.0 "
    "lr:3e-04 loss_h0:0.888 acc_h0:0.615 loss_h5:0.767 acc_h5:0.713 acc:0.713 loss_total:3.237\n"
    "Training:  40%|####      | 921/2300 [03:50<05:44,  4.01step/s]"
)


def test_progress_parsers() -> None:
    assert train_progress(TRAIN_LOG) == "Training 921/2300, eta 05:44, loss 3.237, acc 0.713"
    assert bar_progress("mspacman episodes:  25%|##5       | 8/32 [01:00<03:00,  7.5s/ep]") == (
        "mspacman episodes 8/32, eta 03:00"
    )
    assert bar_progress("no bar here") is None and train_progress("") is None
    assert clock(75) == "1:15" and clock(3725) == "1:02:05"


def test_stage_lines_and_heartbeat(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Start line (name, what, log), live lines while it runs (not on a terminal: every HEARTBEAT_S),
    end line with the elapsed time and the key figure."""
    monkeypatch.setattr(console, "HEARTBEAT_S", 0.0)
    log = tmp_path / "train.log"
    log.write_text(TRAIN_LOG)
    out = io.StringIO()
    with Stage("train round 0", "lerobot-train, 2300 steps", log, train_progress, stream=out) as st:
        threading.Event().wait(2.5)
        st.done("last loss 3.237")
    lines = out.getvalue().splitlines()
    assert lines[0].endswith(f"> train round 0: lerobot-train, 2300 steps (log: {log})")
    assert any("train round 0: Training 921/2300, eta 05:44, loss 3.237" in ln for ln in lines[1:-1])
    assert "= train round 0 done in 0:0" in lines[-1] and lines[-1].endswith(": last loss 3.237")


def test_a_failing_stage_says_so(tmp_path: Path) -> None:
    out = io.StringIO()
    with pytest.raises(SystemExit), Stage("convert round0", "agc-to-lerobot", stream=out):
        raise SystemExit("agc-to-lerobot failed (exit 2)")
    assert "! convert round0 failed after" in out.getvalue().splitlines()[-1]


def test_paths_are_shown_relative_to_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A log under the working directory is named as the user would type it; one elsewhere in full."""
    monkeypatch.chdir(tmp_path)
    assert console.shown(tmp_path / "runs" / "main" / "logs" / "train.log") == "runs/main/logs/train.log"
    assert console.shown(Path("runs/main")) == "runs/main"
    assert console.shown("/elsewhere/train.log") == "/elsewhere/train.log"
    out = io.StringIO()
    with Stage("record", "agc-record", tmp_path / "runs" / "x" / "record.log", stream=out):
        pass
    assert out.getvalue().splitlines()[0].endswith("> record: agc-record (log: runs/x/record.log)")
