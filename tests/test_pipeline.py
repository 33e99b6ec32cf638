"""The main job in miniature, through the real entry points: record -> convert -> train -> DAgger round
-> held-out accuracy -> eval -> report."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_swinplus.pipeline import SCALES, Recipe, round_trajectories, steps_for
from lerobot_swinplus.stages import parse_train_log, train_command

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
    assert [r["step"] for r in parse_train_log(text, log_freq=2, first_step=10)] == [12.0, 14.0]


def test_train_command_continues_from_a_checkpoint(tmp_path: Path) -> None:
    new = train_command(tmp_path / "d", tmp_path / "o", 5, 16, 1, 1, ("--policy.n_obs_steps=2",))
    assert "--policy.type=swinplus" in new and "--policy.n_obs_steps=2" in new
    assert not any(a.startswith("--dataset.eval_split") for a in new)
    more = train_command(
        tmp_path / "d", tmp_path / "o", 5, 16, 1, 1, ("--policy.n_obs_steps=2",), init=tmp_path / "c"
    )
    # Continuing keeps the checkpoint's own config and preprocessor: no type, no policy flags.
    assert f"--policy.path={tmp_path / 'c'}" in more and not any(a.startswith("--policy.type") for a in more)
    assert "--policy.n_obs_steps=2" not in more


def test_recipes_validate() -> None:
    assert SCALES["default"].dagger_rounds >= 1 and "--policy.n_obs_steps=2" in SCALES["default"].policy_args
    assert SCALES["paper"].policy_args == () and SCALES["paper"].dagger_rounds == 0
    with pytest.raises(ValueError, match="dagger_rounds"):
        Recipe("x", episodes=1, epochs=1.0, dagger_rounds=-1)
    with pytest.raises(ValueError, match="noise"):
        Recipe("x", episodes=1, epochs=1.0, noise=2.0)
    assert steps_for(100, 1.0, 16) == 7 and steps_for(1, 0.1, 16) == 1
    with pytest.raises(ValueError, match="dagger_expert_episodes"):
        Recipe("x", episodes=4, epochs=1.0, dagger_expert_episodes=5)
    with pytest.raises(ValueError, match="steps"):
        Recipe("x", episodes=4, epochs=1.0, steps=0)


def test_a_dagger_round_keeps_every_dagger_episode_and_spread_expert_ones() -> None:
    recorded = list(range(40))  # 32 expert episodes, then two rounds of 4 DAgger episodes
    assert round_trajectories(recorded, 32, None) is None  # plain aggregation: everything
    ids = round_trajectories(recorded, 32, 8)
    assert ids[8:] == list(range(32, 40)) and len(ids) == 16
    assert ids[:8] == [0, 4, 9, 13, 18, 22, 27, 31]  # first to last, evenly
    assert round_trajectories(recorded, 32, 32) == recorded
    assert round_trajectories([0, 1, 2], 2, 1) == [0, 2]


@pytest.mark.slow
def test_main_job_tiny(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [str(BIN / "swinplus-pipeline"), "--output", str(out), "--scale", "tiny", "--eval-episodes", "2"]
    cmd += ["--max-episode-steps", "120", "--dagger-steps", "3"]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]

    info = json.loads((out / "report.json").read_text())
    data = info["data"]
    # 2 expert episodes of 100 decisions: the ~60 frozen intro decisions of each are not training frames.
    assert data["expert_episodes"] == 2 and data["expert_decisions"] == 200
    assert data["expert_frames"] == 200 - data["expert_frozen"] and 100 <= data["expert_frozen"] < 160
    assert data["heldout_repeated"] == 0 and data["heldout_frames"] > 0

    # Round bookkeeping: round 1 appended one policy-played episode and continued from round 0.
    r0, r1 = info["rounds"]
    assert r0["round"] == 0 and r0["frames"] == data["expert_frames"] and "played" not in r0
    assert r1["round"] == 1 and r1["steps"] == 3 and r1["frames"] == r0["frames"] + r1["new_frames"]
    assert r1["played"]["episodes"] == 1 and r1["played"]["actors"].get("policy", 0) > 0
    summaries = [json.loads(line) for line in (out / "demos" / "agc_record.jsonl").read_text().splitlines()]
    assert [s["policy"] is not None for s in summaries] == [False, False, True]
    round0 = out / "train" / "round0" / "checkpoints" / "last" / "pretrained_model"
    cfg1 = json.loads(
        (
            out / "train" / "round1" / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
        ).read_text()
    )
    assert Path(cfg1["policy"]["pretrained_path"]) == round0
    assert info["checkpoint"] == "train/round1/checkpoints/last/pretrained_model"
    assert cfg1["policy"]["n_obs_steps"] == 2 and cfg1["policy"]["token_norm"] == "none"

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
    assert "| 1 |" in report  # the DAgger round's row
    assert (out / "curves.png").stat().st_size > 0 and (out / "scores.png").stat().st_size > 0
