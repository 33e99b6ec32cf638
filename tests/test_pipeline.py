"""The main job in miniature, through the real entry points: record -> convert -> train -> DAgger round
-> held-out accuracy -> eval -> report."""

from __future__ import annotations

import json
import math
import operator
import os
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import pytest
from stop_fixtures import assert_no_training_left, sigterm_once_training

from lerobot_swinplus.jobs.commands import (
    finish,
    gather,
    parse_train_log,
    resume_command,
    side_by_side,
    start,
    train_command,
)
from lerobot_swinplus.jobs.recipes import SCALES, Recipe, steps_for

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
    assert not any(a.startswith("--policy.max_pool_frames") for a in new)  # None: the config's default
    pooled = train_command(tmp_path / "d", tmp_path / "o", 5, 16, 1, 1, max_pool_frames=2)
    assert "--policy.max_pool_frames=2" in pooled
    assert not any(a.startswith("--dataset.eval_split") for a in new)
    more = train_command(
        tmp_path / "d",
        tmp_path / "o",
        5,
        16,
        1,
        1,
        ("--policy.n_obs_steps=2",),
        init=tmp_path / "c",
        max_pool_frames=2,
    )
    # Continuing keeps the checkpoint's own config and preprocessor: no type, no policy flags.
    assert f"--policy.path={tmp_path / 'c'}" in more and not any(a.startswith("--policy.type") for a in more)
    assert "--policy.n_obs_steps=2" not in more and "--policy.max_pool_frames=2" not in more


def test_train_command_runs_data_parallel_under_accelerate(tmp_path: Path) -> None:
    one = train_command(tmp_path / "d", tmp_path / "o", 5, 16, 1, 1)
    two = train_command(tmp_path / "d", tmp_path / "o", 5, 16, 1, 1, processes=2)
    assert Path(one[0]).name == "lerobot-train"
    assert Path(two[0]).name == "accelerate" and two[1] == "launch" and "--num_processes=2" in two
    # The same lerobot-train command follows the launcher's own flags, unchanged.
    assert two[two.index(one[0]) :] == one


def test_gather_raises_a_failure_while_the_other_stages_run() -> None:
    release = threading.Event()
    with ThreadPoolExecutor(2) as pool:
        running = pool.submit(release.wait, 60)
        failing = pool.submit(operator.truediv, 1, 0)
        with pytest.raises(ZeroDivisionError):
            gather([running, failing])
        assert not running.done()
        release.set()
        assert gather([running, pool.submit(int, "7")]) == [True, 7]


def test_side_by_side_cancels_the_queued_stages_and_allows_starts_after(tmp_path: Path) -> None:
    """An error in the block: the stage queued behind a running one never starts, and once every
    thread has ended, stages may start again (`stop_all` had held them)."""
    release = threading.Event()
    threading.Timer(2.0, release.set).start()  # lets the running stage end after the error
    with pytest.raises(RuntimeError, match="a stage failed"), side_by_side(1, "t") as pool:
        pool.submit(release.wait, 60)
        queued = pool.submit(int, "1")
        raise RuntimeError("a stage failed")
    assert queued.cancelled()
    log = tmp_path / "ok.log"
    assert finish(start([sys.executable, "-c", "print('ran')"], log), log).endswith("ran\n")


def test_resume_command_replaces_overwrite() -> None:
    argv = ["--output", "runs/x", "--overwrite", "--steps", "5"]
    assert resume_command("swinplus-table4", argv) == "swinplus-table4 --output runs/x --steps 5 --resume"
    assert resume_command("swinplus-pipeline", [*argv, "--resume"]).count("--resume") == 1


def test_recipes_validate() -> None:
    assert SCALES["tiny"].dagger_rounds >= 1 and "--policy.n_obs_steps=2" in SCALES["default"].policy_args
    assert SCALES["paper"].policy_args == () and SCALES["paper"].dagger_rounds == 0
    with pytest.raises(ValueError, match="dagger_rounds"):
        Recipe("x", episodes=1, epochs=1.0, dagger_rounds=-1)
    with pytest.raises(ValueError, match="noise"):
        Recipe("x", episodes=1, epochs=1.0, noise=2.0)
    assert steps_for(100, 1.0, 16) == 7 and steps_for(1, 0.1, 16) == 1
    with pytest.raises(ValueError, match="steps"):
        Recipe("x", episodes=4, epochs=1.0, steps=0)
    with pytest.raises(ValueError, match="train_processes"):
        Recipe("x", episodes=4, epochs=1.0, train_processes=0)
    assert Recipe("x", episodes=4, epochs=1.0, train_processes=2).effective_batch_size == 32


@pytest.mark.slow
def test_main_job_tiny(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [str(BIN / "swinplus-pipeline"), "--output", str(out), "--scale", "tiny", "--eval-episodes", "2"]
    cmd += ["--max-episode-steps", "120", "--dagger-steps", "3"]
    cmd += ["--candidates", "2", "--select-episodes", "2"]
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
    # The recipe's screen pooling reaches every recording (expert, held-out, DAgger, on-policy) and game.
    held = json.loads((out / "heldout" / "agc_record.jsonl").read_text().splitlines()[-1])
    on_policy = json.loads((out / "onpolicy" / "agc_record.jsonl").read_text().splitlines()[-1])
    assert (
        {s["max_pool_frames"] for s in [*summaries, held, on_policy]}
        == {SCALES["tiny"].max_pool_frames}
        == {2}
    )
    for log in ("eval.log", "select_c0.log", "select_c1.log"):
        assert "--env.max_pool_frames=2" in (out / "logs" / log).read_text().splitlines()[0], log
    assert "each screen the max of its last 2 frames" in info["protocol"]
    # Round 0's two candidates: seeds 1000 and 1001, each played on selection seeds 3000-3001 through
    # lerobot-eval; the job kept the higher mean and went on from that checkpoint.
    cands = r0["candidates"]
    assert [c["train_seed"] for c in cands] == [1000, 1001] and r0["select"] == {"seed": 3000, "episodes": 2}
    played = [json.loads((out / "select" / f"c{k}" / "eval_info.json").read_text()) for k in (0, 1)]
    for k in (0, 1):  # the env's episode logs name the seeds played
        assert sorted(f.name for f in (out / "select" / f"episodes_c{k}").iterdir()) == [
            "seed_3000.npz",
            "seed_3001.npz",
        ]
    means = [sum(p["per_task"][0]["metrics"]["sum_rewards"]) / 2 for p in played]
    kept = 0 if means[0] >= means[1] else 1
    assert [c["select_mean"] for c in cands] == means
    assert [c["kept"] for c in cands] == [k == kept for k in (0, 1)]
    for k in (0, 1):
        cfg = (
            out / "train" / f"round0_c{k}" / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
        )
        assert json.loads(cfg.read_text())["seed"] == 1000 + k
    assert f"| {kept} | {1000 + kept} | {means[kept]:.1f} | yes |" in (out / "report.md").read_text()
    round0 = out / "train" / f"round0_c{kept}" / "checkpoints" / "last" / "pretrained_model"
    cfg1 = json.loads(
        (
            out / "train" / "round1" / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
        ).read_text()
    )
    assert Path(cfg1["policy"]["pretrained_path"]) == round0
    assert info["checkpoint"] == "train/round1/checkpoints/last/pretrained_model"
    assert cfg1["policy"]["n_obs_steps"] == 2 and cfg1["policy"]["token_norm"] == "none"
    # The shared checkpoint records its screens, and its card plays them (kept through the DAgger round).
    assert cfg1["policy"]["max_pool_frames"] == 2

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
    # The on-policy agreement: the checkpoint played seed 2000, the expert labelled what it reached.
    on = info["onpolicy"]
    assert on["episodes"] == 1 and on["seed"] == 2000 and on["actors"] == {"policy": 100}
    assert 0 < on["policy_labelled"] < 100 and 0.0 <= on["policy_agreement"] <= 1.0
    assert f"| the policy's own (seeds 2000..2000) | {on['policy_labelled']} |" in report
    # The training curves are the training logs' own figures: the kept candidate's round 0, then the
    # DAgger round's steps after it; and the figures are whole PNGs of the size `report.py` draws.
    logs = [(f"train_round0_c{kept}.log", r0["steps"], 0), ("train_round1.log", r1["steps"], r0["steps"])]
    logged = [
        row
        for log, steps, first in logs
        for row in parse_train_log((out / "logs" / log).read_text(), max(1, steps // 25), first_step=first)
    ]
    assert info["curves"] == logged and len(logged) > r1["steps"]  # round 0's rows, then round 1's
    steps = [row["step"] for row in logged]
    assert steps == sorted(set(steps)) and r0["steps"] < steps[-1] <= r0["steps"] + r1["steps"]
    for row in logged:
        assert all(math.isfinite(row[k]) and row[k] >= 0 for k in ("loss", "loss_h0")), row
        assert all(0 <= row[k] <= 1 for k in ("acc", "acc_h0")), row
    for name, size in (("curves.png", (495, 1320)), ("scores.png", (440, 770))):
        png = cv2.imread(str(out / name))  # 12 x 4.5 and 7 x 4 inches at 110 dpi
        assert png is not None and png.shape[:2] == size and png.std() > 0, name

    # The console: every stage's start and end line, then the score table.
    for stage in STAGES:
        assert f"> {stage}:" in proc.stdout and f"= {stage} done in" in proc.stdout, stage
    assert "| swinplus | 2 |" in proc.stdout and f"report: {out / 'report.md'}" in proc.stdout
    assert "Traceback" not in proc.stdout + proc.stderr

    # What the agent does: filmstrips of the best and worst episode, actions, lerobot-eval's videos.
    watch = info["watch"]
    assert [s["label"] for s in watch["filmstrips"]] == ["best", "worst"] and watch["mismatch"] == ""
    for strip in watch["filmstrips"]:
        assert (out / strip["file"]).stat().st_size > 0 and f"]({strip['file']})" in report
        assert strip["score"] in info["per_episode"]["policy"]
    assert set(watch["actions"]) == {"swinplus", "expert", "random"}
    assert all(abs(sum(f) - 1) < 1e-9 for f in watch["actions"].values())
    assert (out / "actions.png").stat().st_size > 0 and "![actions](actions.png)" in report
    assert [v["seed"] for v in watch["videos"]] == [1000, 1001]
    assert all((out / v["file"]).is_file() and f"]({v['file']})" in report for v in watch["videos"])


STAGES = (
    "record",
    "convert heldout",
    "convert round0",
    "train round 0, candidate 0",
    "train round 0, candidate 1",
    "select",
    "dagger round 1",
    "convert round1",
    "train round 1",
    "held-out accuracy",
    "evaluate",
    "on-policy agreement",
    "report",
)


@pytest.mark.slow
@pytest.mark.parametrize("candidates", [1, 2])
def test_an_interrupted_job_resumes_after_its_last_completed_stage(tmp_path: Path, candidates: int) -> None:
    """SIGTERM during training keeps the completed stages and prints the resume command; `--resume`
    with other flags is refused; `--resume` repeats neither recording nor conversion and completes
    the report. With two candidates training side by side (in threads), both stop."""
    out = tmp_path / "run"
    flags = ["--output", str(out), "--scale", "tiny", "--dagger-rounds", "0", "--eval-episodes", "2"]
    flags += ["--max-episode-steps", "60"]
    if candidates > 1:
        # 4 epochs (40 steps): the candidates must still be training when SIGTERM comes (10 steps took ~1 s
        # under load).
        flags += ["--candidates", str(candidates), "--select-episodes", "1", "--epochs", "4"]
    names = (
        ["train round 0"] if candidates == 1 else [f"train round 0, candidate {k}" for k in range(candidates)]
    )
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    cmd = [str(BIN / "swinplus-pipeline"), *flags]
    logs = [out / "logs" / "train_round0.log"]
    if candidates > 1:
        logs = [out / "logs" / f"train_round0_c{k}.log" for k in range(candidates)]
    rc, stdout, stderr = sigterm_once_training(cmd, logs, env)
    assert rc == 130, stdout[-2000:] + stderr[-2000:]
    assert f"continue with\n  swinplus-pipeline {' '.join(flags)} --resume" in stderr
    assert all(f"! {name} interrupted" in stdout for name in names), stdout[-2000:]
    assert_no_training_left(out)
    state = json.loads((out / "job.json").read_text())
    assert list(state["done"]) == ["record", "convert_heldout", "convert_round0"]
    kept = [
        out / "logs" / "record.log",
        out / "logs" / "convert_round0.log",
        out / "data" / "round0" / "meta" / "info.json",
    ]
    mtimes = [p.stat().st_mtime_ns for p in kept]

    other = subprocess.run(
        [*cmd, "--steps", "7", "--resume"], capture_output=True, text=True, env=env, timeout=120
    )
    assert other.returncode != 0 and "--steps (was None, now 7)" in other.stderr

    done = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, env=env, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert [p.stat().st_mtime_ns for p in kept] == mtimes  # recording and conversion not repeated
    assert "> record:" not in done.stdout and "> convert round0:" not in done.stdout
    assert all(f"> {name}:" in done.stdout for name in names) and "= report done in" in done.stdout
    info = json.loads((out / "report.json").read_text())
    assert [r["round"] for r in info["rounds"]] == [0] and info["rounds"][0]["train_s"] > 0
    assert all(s["n"] == 2 for s in info["scores"].values()) and info["watch"]["filmstrips"]
    assert (out / "report.md").read_text().count("## Game score") == 1
