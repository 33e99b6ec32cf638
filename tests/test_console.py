"""The console lines of the jobs: a stage's start and end, live progress read from its log."""

from __future__ import annotations

import io
import os
import threading
from pathlib import Path

import pytest

from lerobot_swinplus.jobs import console
from lerobot_swinplus.jobs.console import Games, Stage, bar_progress, clock, games_progress, train_progress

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


def test_games_progress_counts_finished_games_and_their_pace(tmp_path: Path, monkeypatch) -> None:
    """The evaluate stage's live line counts the games logged so far (not lerobot-eval's steps against
    its 27,000-step bound), with an eta from the finished games' pace, and says when there is none."""
    t = [100.0]
    policy, expert = tmp_path / "policy", tmp_path / "expert"

    def finish(directory: Path, seeds: range, mtime: float | None = None) -> None:
        directory.mkdir(exist_ok=True)
        for s in seeds:
            (directory / f"seed_{s}.npz").write_bytes(b"")
            if mtime is not None:
                os.utime(directory / f"seed_{s}.npz", (mtime + s, mtime + s))
        (directory / ".seed_99.123.tmp.npz").write_bytes(b"")  # a log being written is no game yet

    one_by_one = games_progress(Games("policy", policy, 30), now=lambda: t[0])
    assert one_by_one("") == "policy games 0/30, eta unknown until a game has ended"
    finish(policy, range(12))
    t[0] += 60  # 12 games in 60 s: 18 more take 90 s
    assert one_by_one("") == "policy games 12/30, eta 1:30"
    finish(policy, range(30))
    assert one_by_one("") == "policy games 30/30"

    rollout = "Running rollout with at most 27000 steps:   3%|3         | 812/27000 [01:02<33:22, 13.1it/s]"
    t[0] = 0.0
    at_once = games_progress(Games("policy", policy, 40, side_by_side=40), now=lambda: t[0])
    assert at_once(rollout) == "policy games 30/40 (40 at once, step 812), eta unknown: all played at once"
    batches = games_progress(Games("policy", policy, 60, side_by_side=20), now=lambda: t[0])
    t[0] = 100.0  # 30 logged = one batch of 20 over in 100 s, two to go
    assert batches(rollout) == "policy games 30/60 (20 at once, step 812), eta 3:20"
    assert "eta unknown until the first 20 have ended" in games_progress(
        Games("policy", tmp_path / "none", 60, side_by_side=20)
    )("")

    # Games played after others (the expert after the random agent) are paced between their own ends;
    # a group with nothing to play (all served from the cache) is left out.
    t[0] = 1000.0
    line = games_progress(
        Games("random", tmp_path / "random", 0),
        Games("expert", expert, 5, paced_from_first=True),
        now=lambda: t[0],
    )
    finish(expert, range(1))
    assert line("") == "expert games 1/5, eta unknown until two games have ended"
    for f in expert.glob("seed_*"):
        f.unlink()
    finish(expert, range(0, 30, 10), mtime=1000.0)  # ended at 1000, 1010, 1020: 10 s a game
    t[0] = 1025.0  # two to go: 20 s, 5 of them already spent on the next one
    assert line("") == "expert games 3/5, eta 0:15"

    # In a Stage, the line is the live line.
    monkeypatch.setattr(console, "HEARTBEAT_S", 0.0)
    log = tmp_path / "eval.log"
    log.write_text(rollout)
    out = io.StringIO()
    with Stage("evaluate", "lerobot-eval", log, games_progress(Games("policy", policy, 40)), stream=out):
        threading.Event().wait(1.5)
    assert any("evaluate: policy games 30/40, eta" in ln for ln in out.getvalue().splitlines()[1:-1])


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_stages_side_by_side_on_a_terminal_print_lines_instead_of_redrawing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """One stage redraws its live line in place; two at once (swinplus-table4's cells) would overwrite
    each other's, so they print heartbeat lines, each whole on its own line."""
    monkeypatch.setattr(console, "HEARTBEAT_S", 0.0)
    log = tmp_path / "train.log"
    log.write_text(TRAIN_LOG)
    alone = _Terminal()
    with Stage("swinplus seed 1: train", "lerobot-train", log, train_progress, stream=alone):
        threading.Event().wait(1.5)
    assert "\r\033[K  swinplus seed 1: train: Training 921/2300" in alone.getvalue()

    side = _Terminal()
    with (
        Stage("swinplus seed 1: train", "lerobot-train", log, train_progress, stream=side),
        Stage("dt seed 1: train", "lerobot-train", log, train_progress, stream=side),
    ):
        threading.Event().wait(2.5)
    lines = [ln.replace("\r\033[K", "") for ln in side.getvalue().split("\n") if ln]
    live = [ln for ln in lines if ": Training 921/2300" in ln]
    assert any("  swinplus seed 1: train:" in ln for ln in live) and any(
        "  dt seed 1: train:" in ln for ln in live
    )
    # Every live line is a whole printed line (time stamp first), not a redraw left on the screen.
    assert all(ln[:2].isdigit() and ln[2] == ":" for ln in live)
    assert sum("done in" in ln for ln in lines) == 2
