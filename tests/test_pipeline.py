"""The main job in miniature, through the real entry points: record -> convert -> train -> eval -> report."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_swinplus.pipeline import parse_train_log

BIN = Path(sys.executable).parent


def test_parse_train_log() -> None:
    text = (
        "INFO 2026 ot_train.py:641 step:2 smpl:16 ep:0 epch:0.1 loss:5.500 grdn:9.0 lr:3.0e-04 updt_s:0.1 "
        "loss_h0:1.4 acc_h0:0.250 acc:0.3 loss_total:5.5\n"
        "Training: 50%\n"
        "INFO 2026 ot_train.py:641 step:1K smpl:32 ep:0 epch:0.2 loss:4.000 grdn:8.0 lr:3.0e-04 updt_s:0.1 "
        "loss_h0:1.0 acc_h0:0.500 acc:0.6 loss_total:4.0\n"
    )
    rows = parse_train_log(text, log_freq=2)
    assert [r["step"] for r in rows] == [2.0, 4.0]
    assert rows[1]["loss"] == 4.0 and rows[1]["acc_h0"] == 0.5 and rows[0]["lr"] == 3e-4


@pytest.mark.slow
def test_main_job_tiny(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [str(BIN / "swinplus-pipeline"), "--output", str(out), "--scale", "tiny", "--eval-episodes", "2"]
    cmd += ["--max-episode-steps", "120"]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]

    info = json.loads((out / "report.json").read_text())
    assert info["dataset"]["episodes"] == 2 and info["dataset"]["frames"] == 80  # 2 episodes x 40 decisions
    assert set(info["scores"]) == {"swinplus", "random", "expert"}
    assert all(s["n"] == 2 for s in info["scores"].values())
    assert info["per_episode"]["seeds"] == [1000, 1001]
    assert len(info["heldout"]["heads"]) == 6 and 0.0 <= info["heldout"]["mean"] <= 1.0
    assert info["curves"] and "loss_h5" in info["curves"][-1]
    # The policy's scores are lerobot-eval's own.
    eval_info = json.loads((out / "eval" / "eval_info.json").read_text())
    assert info["per_episode"]["policy"] == eval_info["per_task"][0]["metrics"]["sum_rewards"]
    report = (out / "report.md").read_text()
    assert "| swinplus | 2 |" in report and "| expert | 2 |" in report and "Held-out accuracy" in report
    assert (out / "curves.png").stat().st_size > 0 and (out / "scores.png").stat().st_size > 0
