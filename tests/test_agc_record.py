"""`agc-record`: AGC v2 files that replay, convert, append, and survive Ctrl-C."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from dataset_tools import agc_record
from dataset_tools.agc_layout import ALE_ACTION_IDS, PAPER_ACTIONS, screens_dir, trajectory_path
from dataset_tools.agc_parser import read_trajectory
from dataset_tools.agc_record import RecordingInterrupted, main, record
from lerobot_swinplus.envs import AtariEnv

GAME = "mspacman"
# The game holds still for ~65 decisions after reset; 90 includes real play.
STEPS = 90
PAPER_IDS = {ALE_ACTION_IDS[n] for n in PAPER_ACTIONS}


def _screen(root: Path, traj_id: int, k: int) -> np.ndarray:
    bgr = cv2.imread(str(screens_dir(root, GAME, traj_id) / f"{k}.png"), cv2.IMREAD_COLOR)
    return bgr[..., ::-1]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    root = tmp_path_factory.mktemp("demo")
    return root, record(GAME, 1, root, seed=3, max_steps=STEPS, depth=3, shallow_depth=2, progress=False)


def test_layout_and_rows(recorded: tuple[Path, list[dict]]) -> None:
    root, summaries = recorded
    (s,) = summaries
    assert s["traj_id"] == 0 and s["decisions"] == STEPS and s["rows"] == STEPS + 1
    traj = read_trajectory(trajectory_path(root, GAME, 0))
    assert traj.dialect == "v2" and traj.meta_id == 0
    assert trajectory_path(root, GAME, 0).read_text().splitlines()[1] == "frame,reward,score,terminal,action"
    assert list(traj.frame) == list(range(STEPS + 1))
    assert set(traj.action[:-1].tolist()) <= PAPER_IDS
    assert traj.action[-1] == ALE_ACTION_IDS["NOOP"]
    # Running score = sum of rewards so far; the final row carries the last decision's reward.
    np.testing.assert_array_equal(traj.score, np.cumsum(traj.reward))
    assert traj.score[-1] == s["score"] and not traj.terminal.any()  # cut by max_steps, not game over
    assert len(list(screens_dir(root, GAME, 0).glob("*.png"))) == STEPS + 1
    assert json.loads((root / agc_record.SUMMARY_FILE).read_text().splitlines()[0]) == s


def test_replaying_the_actions_reproduces_the_screens(recorded: tuple[Path, list[dict]]) -> None:
    """Screen k is what the expert saw before action k: replaying the actions from the same seed
    (sticky actions included) must show the same screens."""
    root, _ = recorded
    traj = read_trajectory(trajectory_path(root, GAME, 0))
    env = AtariEnv()
    obs, _ = env.reset(seed=3)
    class_of = {ALE_ACTION_IDS[n]: k for k, n in enumerate(PAPER_ACTIONS)}
    for k in range(STEPS):
        np.testing.assert_array_equal(_screen(root, 0, k), obs["pixels"], err_msg=f"screen {k}")
        obs, reward, *_ = env.step(class_of[int(traj.action[k])])
        assert reward == traj.reward[k + 1]
    np.testing.assert_array_equal(_screen(root, 0, STEPS), obs["pixels"])
    env.close()


def test_agc_to_lerobot_reads_it(recorded: tuple[Path, list[dict]], tmp_path: Path) -> None:
    from lerobot.datasets import LeRobotDataset

    from dataset_tools.agc_to_lerobot import convert

    root, _ = recorded
    out = tmp_path / "lerobot"
    convert(root, GAME, out, fps=15, workers=1)
    ds = LeRobotDataset("local/agc_mspacman", root=out)
    traj = read_trajectory(trajectory_path(root, GAME, 0))
    assert ds.num_frames == STEPS  # the final NOOP row is not a training frame
    class_of = {ALE_ACTION_IDS[n]: k for k, n in enumerate(PAPER_ACTIONS)}
    for k in (0, STEPS // 2, STEPS - 1):
        item = ds[k]
        assert int(item["action"].reshape(-1)[0]) == class_of[int(traj.action[k])]
        image = (item["observation.image"].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        np.testing.assert_array_equal(image, _screen(root, 0, k))


def test_ids_append_refuse_and_overwrite(tmp_path: Path) -> None:
    kw = {"max_steps": 2, "depth": 2, "shallow_depth": 1, "progress": False}
    assert [s["traj_id"] for s in record(GAME, 2, tmp_path, **kw)] == [0, 1]
    assert [s["traj_id"] for s in record(GAME, 1, tmp_path, **kw)] == [2]  # appends
    with pytest.raises(FileExistsError, match=r"\[1\]"):
        record(GAME, 1, tmp_path, first_id=1, **kw)
    (screens_dir(tmp_path, GAME, 1) / "99.png").write_bytes(b"stale")
    assert record(GAME, 1, tmp_path, first_id=1, overwrite=True, **kw)[0]["traj_id"] == 1
    assert len(list(screens_dir(tmp_path, GAME, 1).glob("*.png"))) == 3  # the stale screen is gone


def test_ctrl_c_keeps_only_whole_episodes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_write = agc_record.write_screen
    calls = {"n": 0}

    def write_then_interrupt(path: Path, rgb: np.ndarray) -> None:
        calls["n"] += 1
        if calls["n"] == 8:  # episode 0 writes 5 screens; this is episode 1's third
            raise KeyboardInterrupt
        real_write(path, rgb)

    monkeypatch.setattr(agc_record, "write_screen", write_then_interrupt)
    with pytest.raises(RecordingInterrupted) as info:
        record(GAME, 3, tmp_path, max_steps=4, depth=2, shallow_depth=1, progress=False)
    assert [s["traj_id"] for s in info.value.finished] == [0]
    assert sorted(p.name for p in (tmp_path / "trajectories" / GAME).iterdir()) == ["0.txt"]
    assert sorted(p.name for p in (tmp_path / "screens" / GAME).iterdir()) == ["0"]
    assert len(read_trajectory(trajectory_path(tmp_path, GAME, 0))) == 5


def test_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [
        "--episodes",
        "1",
        "--output",
        str(tmp_path),
        "--max-steps",
        "3",
        "--depth",
        "2",
        "--shallow-depth",
        "1",
        "--no-progress",
    ]
    assert main(argv) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert json.loads(lines[0])["decisions"] == 3 and json.loads(lines[-1])["episodes"] == 1
    assert main([*argv, "--first-id", "0"]) == 2  # refuses to overwrite
    assert "already exist" in capsys.readouterr().err


def test_expert_and_random_baselines_share_the_protocol() -> None:
    from lerobot_swinplus.expert import play_expert_episode, play_random_episode

    expert = play_expert_episode(seed=1000, max_episode_steps=120)
    random = play_random_episode(seed=1000, max_episode_steps=120)
    for r in (expert, random):
        assert r["seed"] == 1000 and r["length"] == 120 and not r["terminated"] and r["score"] >= 0
    again = play_random_episode(seed=1000, max_episode_steps=120)
    assert (again["score"], again["length"]) == (random["score"], random["length"])  # seeded
    with pytest.raises(ValueError, match="presses"):
        play_expert_episode(seed=0, max_episode_steps=1, action_names=("UP", "DOWN"))
