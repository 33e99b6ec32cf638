"""`agc-record`: AGC v2 files that replay, convert, append, and survive Ctrl-C."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import psutil  # comes with accelerate, a lerobot dependency
import pytest

from dataset_tools.agc_layout import ALE_ACTION_IDS, PAPER_ACTIONS, read_actors, screens_dir, trajectory_path
from dataset_tools.agc_parser import read_trajectory
from lerobot_swinplus.game import AtariEnv, recorder
from lerobot_swinplus.game.record_cli import build_parser, main
from lerobot_swinplus.game.recorder import RecordingInterrupted, record

GAME = "mspacman"
# The game holds still for ~60 decisions after reset (frozen: NOOP labels); 120 includes real play.
STEPS = 120
PAPER_IDS = {ALE_ACTION_IDS[n] for n in PAPER_ACTIONS}
NOOP = ALE_ACTION_IDS["NOOP"]
CLASS_OF = {ALE_ACTION_IDS[n]: k for k, n in enumerate(PAPER_ACTIONS)}


def _screen(root: Path, traj_id: int, k: int) -> np.ndarray:
    bgr = cv2.imread(str(screens_dir(root, GAME, traj_id) / f"{k}.png"), cv2.IMREAD_COLOR)
    return bgr[..., ::-1]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    root = tmp_path_factory.mktemp("demo")
    return root, record(GAME, 1, root, seed=3, max_steps=STEPS, noise=0.2, progress=False)


def test_layout_and_rows(recorded: tuple[Path, list[dict]]) -> None:
    root, summaries = recorded
    (s,) = summaries
    assert s["traj_id"] == 0 and s["decisions"] == STEPS and s["rows"] == STEPS + 1
    traj = read_trajectory(trajectory_path(root, GAME, 0))
    assert traj.dialect == "v2" and traj.meta_id == 0
    assert trajectory_path(root, GAME, 0).read_text().splitlines()[1] == "frame,reward,score,terminal,action"
    assert list(traj.frame) == list(range(STEPS + 1))
    labels = traj.action[:-1].tolist()
    assert set(labels) <= PAPER_IDS | {NOOP} and traj.action[-1] == NOOP
    # The intro is frozen (NOOP), then the expert labels every decision that matters.
    assert labels[:50] == [NOOP] * 50 and labels[-1] != NOOP
    assert s["frozen"] == labels.count(NOOP) and 50 <= s["frozen"] < STEPS - 30
    assert sum(s["labels"].values()) == STEPS - s["frozen"] and "NOOP" not in s["labels"]
    # Running score = sum of rewards so far; the final row carries the last decision's reward.
    np.testing.assert_array_equal(traj.score, np.cumsum(traj.reward))
    assert traj.score[-1] == s["score"] and not traj.terminal.any()  # cut by max_steps, not game over
    assert len(list(screens_dir(root, GAME, 0).glob("*.png"))) == STEPS + 1
    assert json.loads((root / recorder.SUMMARY_FILE).read_text().splitlines()[0]) == s
    actors, pressed = read_actors(root, GAME, 0)
    assert len(actors) == STEPS and sum(s["actors"].values()) == STEPS
    assert set(actors) == {"expert", "noise"} and s["actors"]["noise"] == actors.count("noise")
    # The expert pressed its own label wherever it acted on a labelled state.
    assert all(
        p == a for p, a, who in zip(pressed, labels, actors, strict=True) if who == "expert" and a != NOOP
    )


def test_replaying_the_pressed_actions_reproduces_the_screens(recorded: tuple[Path, list[dict]]) -> None:
    """Screen k is the state before decision k: replaying the pressed buttons from the same seed and
    no-op start (sticky actions included) must show the same screens and rewards."""
    root, (s,) = recorded
    traj = read_trajectory(trajectory_path(root, GAME, 0))
    _, pressed = read_actors(root, GAME, 0)
    env = AtariEnv()
    env.reset(seed=3)
    obs = env.idle(s["noop_frames"])
    for k in range(STEPS):
        np.testing.assert_array_equal(_screen(root, 0, k), obs["pixels"], err_msg=f"screen {k}")
        obs, reward, *_ = env.step(CLASS_OF[pressed[k]])
        assert reward == traj.reward[k + 1]
    np.testing.assert_array_equal(_screen(root, 0, STEPS), obs["pixels"])
    env.close()


def test_agc_to_lerobot_keeps_the_labelled_decisions(
    recorded: tuple[Path, list[dict]], tmp_path: Path
) -> None:
    """Frozen decisions (NOOP) are dropped and counted; every other decision is one frame whose action
    is the expert's label and whose image is the recorded screen."""
    from lerobot.datasets import LeRobotDataset

    from dataset_tools.agc_to_lerobot import convert

    root, (s,) = recorded
    out = tmp_path / "lerobot"
    summary = convert(root, GAME, out, fps=15, workers=1)
    ds = LeRobotDataset("local/agc_mspacman", root=out)
    traj = read_trajectory(trajectory_path(root, GAME, 0))
    kept = [k for k in range(STEPS) if traj.action[k] != NOOP]
    assert ds.num_frames == len(kept) == STEPS - s["frozen"]
    assert summary["frames"]["kept"] == len(kept)
    for i, k in enumerate(kept):
        assert int(ds[i]["action"].reshape(-1)[0]) == CLASS_OF[int(traj.action[k])], f"frame {i}"
    for i in (0, len(kept) - 1):
        image = (ds[i]["observation.image"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        np.testing.assert_array_equal(image, _screen(root, 0, kept[i]))


def test_dagger_presses_the_policy_with_probability_one_minus_beta(tmp_path: Path) -> None:
    """`--policy CKPT --beta B`: the checkpoint's choice (through lerobot-eval's calls) is pressed on
    about 1 - B of the decisions, the expert's label is written on every labelled one, and B = 1
    records exactly what plain recording does."""
    from lerobot_fixtures import make_checkpoint

    from lerobot_swinplus.game.play import PolicyPlayer

    ckpt = make_checkpoint(tmp_path / "ckpt")
    kw = {"max_steps": STEPS, "progress": False}
    (s,) = record(GAME, 1, tmp_path / "dagger", seed=4, policy=ckpt, beta=0.3, **kw)
    actors, pressed = read_actors(tmp_path / "dagger", GAME, 0)
    assert s["policy"] == str(ckpt) and s["actors"] == {
        "expert": actors.count("expert"),
        "policy": actors.count("policy"),
    }
    assert 0.55 < actors.count("policy") / STEPS < 0.85
    player = PolicyPlayer(ckpt)
    player.reset()
    for k, (who, ale_id) in enumerate(zip(actors, pressed, strict=True)):
        choice = player(_screen(tmp_path / "dagger", 0, k))  # the player sees every screen, in order
        if who == "policy":
            assert CLASS_OF[ale_id] == choice, f"decision {k}"
    labels = read_trajectory(trajectory_path(tmp_path / "dagger", GAME, 0)).action[:-1]
    assert set(labels.tolist()) <= PAPER_IDS | {NOOP} and (labels != NOOP).sum() >= 30
    # On-policy agreement: the policy's presses on labelled states, against the labels written.
    mine = [k for k, who in enumerate(actors) if who == "policy" and labels[k] != NOOP]
    assert s["policy_labelled"] == len(mine) > 0
    assert s["policy_agreed"] == sum(int(pressed[k] == labels[k]) for k in mine)

    record(GAME, 1, tmp_path / "plain", seed=4, **kw)
    record(GAME, 1, tmp_path / "beta1", seed=4, policy=ckpt, beta=1.0, **kw)
    for name in ("trajectories/mspacman/0.txt", "actors/mspacman/0.csv"):
        assert (tmp_path / "plain" / name).read_text() == (tmp_path / "beta1" / name).read_text()
    for k in (0, STEPS // 2, STEPS):
        np.testing.assert_array_equal(_screen(tmp_path / "plain", 0, k), _screen(tmp_path / "beta1", 0, k))


def test_workers_record_the_same_episodes(tmp_path: Path) -> None:
    kw = {"max_steps": 70, "progress": False}
    one = record(GAME, 2, tmp_path / "one", seed=8, **kw)
    two = record(GAME, 2, tmp_path / "two", seed=8, workers=2, **kw)
    assert [(s["traj_id"], s["score"], s["labels"]) for s in one] == [
        (s["traj_id"], s["score"], s["labels"]) for s in two
    ]
    for t in (0, 1):
        name = f"trajectories/mspacman/{t}.txt"
        assert (tmp_path / "one" / name).read_text() == (tmp_path / "two" / name).read_text()


def test_pooling_changes_the_screens_not_the_labels(tmp_path: Path) -> None:
    """`max_pool_frames` changes only what the screens show: the expert's labels, the presses and the
    rewards are the same, and each pooled screen is at least the last frame, pixel by pixel."""
    kw = {"max_steps": STEPS, "noise": 0.2, "progress": False}
    record(GAME, 1, tmp_path / "last", seed=3, max_pool_frames=1, **kw)
    record(GAME, 1, tmp_path / "pooled", seed=3, max_pool_frames=2, **kw)
    for name in ("trajectories/mspacman/0.txt", "actors/mspacman/0.csv"):
        assert (tmp_path / "last" / name).read_text() == (tmp_path / "pooled" / name).read_text()
    differ = 0
    for k in range(STEPS + 1):
        last, pooled = _screen(tmp_path / "last", 0, k), _screen(tmp_path / "pooled", 0, k)
        assert (pooled >= last).all()
        differ += int(not np.array_equal(pooled, last))
    assert differ > STEPS // 4
    with pytest.raises(ValueError, match="--max-pool-frames must be in"):
        record(GAME, 1, tmp_path / "bad", max_pool_frames=5, **kw)
    with pytest.raises(ValueError, match="--noise must be in"):
        record(GAME, 1, tmp_path / "bad", **{**kw, "noise": 2.0})


def test_ids_append_refuse_and_overwrite(tmp_path: Path) -> None:
    kw = {"max_steps": 2, "progress": False}
    assert [s["traj_id"] for s in record(GAME, 2, tmp_path, **kw)] == [0, 1]
    assert [s["traj_id"] for s in record(GAME, 1, tmp_path, **kw)] == [2]  # appends
    with pytest.raises(FileExistsError, match=r"\[1\]"):
        record(GAME, 1, tmp_path, first_id=1, **kw)
    (screens_dir(tmp_path, GAME, 1) / "99.png").write_bytes(b"stale")
    assert record(GAME, 1, tmp_path, first_id=1, overwrite=True, **kw)[0]["traj_id"] == 1
    assert len(list(screens_dir(tmp_path, GAME, 1).glob("*.png"))) == 3  # the stale screen is gone


def test_ctrl_c_keeps_only_whole_episodes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_write = recorder.write_screen
    calls = {"n": 0}

    def write_then_interrupt(path: Path, rgb: np.ndarray) -> None:
        calls["n"] += 1
        if calls["n"] == 8:  # episode 0 writes 5 screens; this is episode 1's third
            raise KeyboardInterrupt
        real_write(path, rgb)

    monkeypatch.setattr(recorder, "write_screen", write_then_interrupt)
    with pytest.raises(RecordingInterrupted) as info:
        record(GAME, 3, tmp_path, max_steps=4, progress=False)
    assert [s["traj_id"] for s in info.value.finished] == [0]
    assert sorted(p.name for p in (tmp_path / "trajectories" / GAME).iterdir()) == ["0.txt"]
    assert sorted(p.name for p in (tmp_path / "screens" / GAME).iterdir()) == ["0"]
    assert len(read_trajectory(trajectory_path(tmp_path, GAME, 0))) == 5


@pytest.mark.slow
def test_sigterm_to_agc_record_alone_ends_its_workers(tmp_path: Path) -> None:
    """A job stops agc-record with SIGTERM to its process alone, which its workers never receive: they
    must still end with it, at once (they once recorded on, orphaned, after the job had killed
    agc-record), and the episodes they were recording are removed."""
    cmd = [str(Path(sys.executable).parent / "agc-record"), "--episodes", "6", "--workers", "2"]
    cmd += ["--output", str(tmp_path), "--no-progress"]
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 120
        # Both workers are playing once each has written screens of its first episode.
        while len([d for d in (tmp_path / "screens" / GAME).glob("*") if any(d.iterdir())]) < 2:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the workers never started recording"
            time.sleep(0.2)
        workers = psutil.Process(proc.pid).children(recursive=True)
        assert len([w for w in workers if "spawn_main" in " ".join(w.cmdline())]) == 2
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=60)
        assert proc.returncode == 130, stderr[-2000:]
        _, alive = psutil.wait_procs(workers, timeout=10)
        assert not alive, [w.cmdline() for w in alive]
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    # The two episodes under way were ended, not played out (a full expert game is thousands of
    # decisions, so neither can have finished in the moment before the signal): nothing is kept.
    assert not list((tmp_path / "trajectories" / GAME).glob("*.txt"))
    assert not list((tmp_path / "screens" / GAME).iterdir())
    assert not list(tmp_path.rglob("*.partial"))
    assert "interrupted; kept 0 finished episode(s)" in stderr


def test_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [
        "--episodes",
        "1",
        "--output",
        str(tmp_path),
        "--max-steps",
        "3",
        "--no-progress",
    ]
    assert main(argv) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert json.loads(lines[0])["decisions"] == 3 and json.loads(lines[-1])["episodes"] == 1
    assert main([*argv, "--first-id", "0"]) == 2  # refuses to overwrite
    assert "already exist" in capsys.readouterr().err


@pytest.mark.parametrize(
    "flag", ["--late", "--keep-frozen", "--ghost-rule", "--depth", "--shallow-depth", "--danger-radius"]
)
def test_retired_flags_are_gone(flag: str, capsys: pytest.CaptureFixture[str]) -> None:
    """The levers measured and not adopted (kept at the git tag `retired-levers`) are neither in the
    help nor accepted."""
    assert flag not in build_parser().format_help()
    with pytest.raises(SystemExit) as e:
        main(["--output", "unused", flag, "1"])
    assert e.value.code == 2 and "unrecognized arguments" in capsys.readouterr().err


def test_expert_and_random_baselines_share_the_protocol() -> None:
    from lerobot_swinplus.game.expert import play_expert_episode, play_random_episode

    expert = play_expert_episode(seed=1000, max_episode_steps=120)
    random = play_random_episode(seed=1000, max_episode_steps=120)
    for r in (expert, random):
        assert r["seed"] == 1000 and r["length"] == 120 and not r["terminated"] and r["score"] >= 0
    again = play_random_episode(seed=1000, max_episode_steps=120)
    assert (again["score"], again["length"]) == (random["score"], random["length"])  # seeded
    with pytest.raises(ValueError, match="presses"):
        play_expert_episode(seed=0, max_episode_steps=1, action_names=("UP", "DOWN"))


def test_baselines_in_two_processes_equal_one_in_seed_order() -> None:
    from lerobot_swinplus.jobs.commands import baseline_scores

    seeds = [1000, 1001, 1002]
    kwargs = {"max_episode_steps": 300}
    # cache=False: every call plays its games (a cached score would make the comparison empty).
    serial = baseline_scores("random", seeds, kwargs, progress=False, cache=False)
    assert len(set(serial)) > 1  # the seeds' games differ, so the order below is checked
    assert baseline_scores("random", seeds, kwargs, progress=False, workers=2, cache=False) == serial
    assert (
        baseline_scores("random", seeds[::-1], kwargs, progress=False, workers=2, cache=False) == serial[::-1]
    )
