"""The `atari` env: gym contract, action-name mapping, TimeLimit, lerobot's factory (sync and async)."""

from __future__ import annotations

import json
import sys

import ale_py
import gymnasium as gym
import numpy as np
import pytest

from dataset_tools.agc_layout import ALE_ACTION_IDS, PAPER_ACTIONS
from lerobot_swinplus.game import AtariEnv, AtariEnvConfig, check_action_names, map_action_names


def _inner_action_set(env: AtariEnv) -> list[ale_py.Action]:
    """The wrapped ALE env's own action list (env action number -> ALE action)."""
    return list(env._ale_env.unwrapped._action_set)


def test_registered_with_lerobot_and_gym() -> None:
    from lerobot.envs.configs import EnvConfig

    assert EnvConfig.get_choice_class("atari") is AtariEnvConfig
    cfg = AtariEnvConfig()
    assert cfg.gym_id == "gym_atari/MsPacman-v5"
    assert cfg.gym_id in gym.registry
    assert cfg.time_limit == 108_000 // 4
    assert cfg.action_names == list(PAPER_ACTIONS)


def test_policy_features_from_env() -> None:
    from lerobot.configs import FeatureType
    from lerobot.envs.utils import env_to_policy_features

    feats = env_to_policy_features(AtariEnvConfig())
    assert feats["action"].type is FeatureType.ACTION and feats["action"].shape == (1,)
    assert feats["observation.image"].type is FeatureType.VISUAL
    assert feats["observation.image"].shape == (3, 210, 160)


def test_reset_step_shapes_and_dtypes() -> None:
    env = gym.make("gym_atari/MsPacman-v5", disable_env_checker=True)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"pixels"}
    assert obs["pixels"].shape == (210, 160, 3) and obs["pixels"].dtype == np.uint8
    assert env.observation_space.contains(obs)
    assert info["lives"] == 3
    for action in (1, np.int64(2), np.array([3], dtype=np.int64)):
        obs, reward, terminated, truncated, info = env.step(action)
        assert obs["pixels"].shape == (210, 160, 3) and obs["pixels"].dtype == np.uint8
        assert isinstance(reward, float) and isinstance(terminated, bool) and isinstance(truncated, bool)
    frame = env.render()
    assert frame.shape == (210, 160, 3) and frame.dtype == np.uint8
    assert env.unwrapped.metadata["render_fps"] == 15
    assert env.unwrapped.task == "MsPacman-v5" and "MsPacman" in env.unwrapped.task_description
    env.close()


def test_class_index_presses_the_named_action() -> None:
    env = AtariEnv(task="MsPacman-v5")
    # Ms. Pac-Man's minimal set is NOOP, UP, RIGHT, LEFT, DOWN, ...: class k is not env action k.
    assert env.game_action_meanings()[:5] == ["NOOP", "UP", "RIGHT", "LEFT", "DOWN"]
    pressed = _inner_action_set(env)
    for k, name in enumerate(PAPER_ACTIONS):
        assert pressed[env.class_to_env_action(k)] == ale_py.Action(ALE_ACTION_IDS[name])
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([PAPER_ACTIONS.index("LEFT")], dtype=np.int64))
    assert info["ale_action"] == ALE_ACTION_IDS["LEFT"] == 4
    env.close()


def test_other_orders_and_full_action_space() -> None:
    env = AtariEnv(action_names=("LEFT", "DOWN"), full_action_space=True)
    assert env.action_space.n == 2
    pressed = _inner_action_set(env)
    assert pressed[env.class_to_env_action(0)] == ale_py.Action.LEFT
    assert pressed[env.class_to_env_action(1)] == ale_py.Action.DOWN
    env.close()


def test_bad_action_names_and_indices_fail_loudly() -> None:
    meanings = ["NOOP", "UP", "RIGHT", "LEFT", "DOWN"]
    with pytest.raises(ValueError, match="not in this game's action set"):
        map_action_names(["UP", "FIRE"], meanings)
    with pytest.raises(ValueError, match="unknown ALE action"):
        map_action_names(["JUMP"], meanings)
    with pytest.raises(ValueError, match="duplicates"):
        map_action_names(["UP", "UP"], meanings)
    env = AtariEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="out of range"):
        env.step(4)
    with pytest.raises(ValueError, match="integer class index"):
        env.step(np.array([0.5]))
    env.close()


def test_same_seed_same_episode() -> None:
    """Sticky actions draw from the emulator's RNG, which reset(seed) reseeds: episodes replay."""
    screens = []
    for _ in range(2):
        env = AtariEnv()
        obs, _ = env.reset(seed=7)
        for t in range(120):
            obs, *_ = env.step(t // 10 % 4)
        screens.append(obs["pixels"])
        env.close()
    np.testing.assert_array_equal(screens[0], screens[1])


def test_one_pooled_frame_is_ale_v5_and_two_are_the_max_of_the_last_two() -> None:
    """`max_pool_frames=1` replays ALE v5's own frameskip-4 env exactly (screens, rewards, ends, sticky
    actions included); with 2 the screen is the pixel-wise max of the decision's last two emulator
    frames, as a frameskip-1 ALE shows them, and the game (rewards, ends) is the same."""
    v5 = gym.make("ALE/MsPacman-v5", frameskip=4, repeat_action_probability=0.25, disable_env_checker=True)
    single = gym.make(
        "ALE/MsPacman-v5", frameskip=1, repeat_action_probability=0.25, disable_env_checker=True
    )
    last, pooled = AtariEnv(max_pool_frames=1), AtariEnv(max_pool_frames=2)
    first = [e.reset(seed=11)[0] for e in (v5, single)]
    first += [e.reset(seed=11)[0]["pixels"] for e in (last, pooled)]
    for screen in first[1:]:
        np.testing.assert_array_equal(screen, first[0])
    rng = np.random.default_rng(0)
    differ = 0
    for _ in range(150):
        k = int(rng.integers(4))
        screen, reward, terminated, truncated, info = v5.step(last.env_action_index[k])
        frames, single_reward = [], 0.0
        for _ in range(4):
            frame, r, *_ = single.step(last.env_action_index[k])
            frames.append(frame)
            single_reward += r
        obs_last, reward_last, terminated_last, truncated_last, info_last = last.step(k)
        obs_pooled, reward_pooled, *_ = pooled.step(k)
        np.testing.assert_array_equal(obs_last["pixels"], screen)
        np.testing.assert_array_equal(frames[-1], screen)
        np.testing.assert_array_equal(obs_pooled["pixels"], np.maximum(frames[-2], frames[-1]))
        assert reward == reward_last == reward_pooled == single_reward
        assert (terminated, truncated) == (terminated_last, truncated_last)
        assert {key: info[key] for key in ("lives", "episode_frame_number", "frame_number")} == {
            key: info_last[key] for key in ("lives", "episode_frame_number", "frame_number")
        }
        differ += int(not np.array_equal(obs_pooled["pixels"], screen))
    assert differ > 50  # the ghosts flicker: most pooled screens show more than the last frame
    for e in (v5, single, last, pooled):
        e.close()


def test_max_pool_frames_is_checked() -> None:
    for bad in (0, 5):
        with pytest.raises(ValueError, match="max_pool_frames must be in"):
            AtariEnv(max_pool_frames=bad)
        with pytest.raises(ValueError, match="max_pool_frames must be in"):
            AtariEnvConfig(max_pool_frames=bad)
    assert AtariEnvConfig(max_pool_frames=1).gym_kwargs["max_pool_frames"] == 1


def test_time_limit_truncates() -> None:
    cfg = AtariEnvConfig(max_episode_steps=5)
    env = gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)
    assert env.get_wrapper_attr("_max_episode_steps") == 5
    env.reset(seed=0)
    flags = [env.step(0)[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    env.close()


@pytest.mark.parametrize("use_async", [False, True])
def test_lerobot_make_env_vectorised(use_async: bool) -> None:
    from lerobot.envs.factory import make_env

    cfg = AtariEnvConfig(max_episode_steps=8)
    vec = make_env(cfg, n_envs=2, use_async_envs=use_async)[cfg.type][0]
    try:
        assert isinstance(vec, gym.vector.AsyncVectorEnv if use_async else gym.vector.SyncVectorEnv)
        obs, _ = vec.reset(seed=[0, 1])
        assert obs["pixels"].shape == (2, 210, 160, 3) and obs["pixels"].dtype == np.uint8
        # lerobot-eval steps with the policy's (B, 1) int64 actions.
        for _ in range(8):
            obs, reward, terminated, truncated, _ = vec.step(np.array([[2], [1]], dtype=np.int64))
        assert reward.shape == (2,) and truncated.all()
        assert list(vec.call("_max_episode_steps")) == [8, 8]
        assert list(vec.call("task")) == ["MsPacman-v5"] * 2
        assert all("MsPacman" in d for d in vec.call("task_description"))
        assert np.stack(vec.call("render")).shape == (2, 210, 160, 3)
    finally:
        vec.close()


def test_env_adopts_policy_names_from_the_command_line(tmp_path, monkeypatch) -> None:
    (tmp_path / "config.json").write_text(json.dumps({"type": "swinplus", "action_names": ["LEFT", "UP"]}))
    monkeypatch.setattr(sys, "argv", ["lerobot-eval", f"--policy.path={tmp_path}", "--env.type=atari"])
    assert AtariEnvConfig().action_names == ["LEFT", "UP"]
    # An explicit --env.action_names that disagrees with the policy is refused.
    monkeypatch.setattr(
        sys, "argv", ["lerobot-eval", f"--policy.path={tmp_path}", "--env.action_names=[UP,LEFT]"]
    )
    with pytest.raises(ValueError, match="differ from the env's"):
        AtariEnvConfig(action_names=["UP", "LEFT"])
    assert AtariEnvConfig(action_names=["LEFT", "UP"]).action_names == ["LEFT", "UP"]


def test_env_plays_on_the_screens_the_policy_was_trained_on(tmp_path, monkeypatch, caplog) -> None:
    """The checkpoint's `max_pool_frames` becomes the env's, from a local folder or a hub id; an
    explicit --env.max_pool_frames wins, with a warning."""
    import lerobot_swinplus.policy.saved_config as saved_config

    config = {"type": "swinplus", "action_names": ["LEFT", "UP"], "max_pool_frames": 2}
    (tmp_path / "config.json").write_text(json.dumps(config))
    monkeypatch.setattr(sys, "argv", ["lerobot-eval", f"--policy.path={tmp_path}", "--env.type=atari"])
    assert AtariEnvConfig().max_pool_frames == 2
    asked = []

    def hub_download(repo_id: str, filename: str, **kwargs) -> str:
        asked.append((repo_id, filename))
        return str(tmp_path / filename)

    monkeypatch.setattr(saved_config, "hf_hub_download", hub_download)
    monkeypatch.setattr(sys, "argv", ["lerobot-eval", "--policy.path=user/swinplus-mspacman"])
    env = AtariEnvConfig()
    assert (env.action_names, env.max_pool_frames) == (["LEFT", "UP"], 2)
    assert asked == [("user/swinplus-mspacman", "config.json")]
    monkeypatch.setattr(sys, "argv", ["lerobot-eval", f"--policy.path={tmp_path}", "--env.max_pool_frames=1"])
    with caplog.at_level("WARNING"):
        assert AtariEnvConfig(max_pool_frames=1).max_pool_frames == 1
    assert "pooled over 2 frames" in caplog.text


def test_check_action_names() -> None:
    check_action_names(PAPER_ACTIONS, list(PAPER_ACTIONS))
    with pytest.raises(ValueError, match="wrong buttons"):
        check_action_names(["UP", "LEFT", "RIGHT", "DOWN"], PAPER_ACTIONS)


def test_episode_log_records_what_was_pressed_and_seen(tmp_path) -> None:
    """`episode_log_dir`: a seeded episode writes the classes pressed, the rewards and snapshots; a
    TimeLimit cut (outside the env) is saved at the vector env's auto-reset, unseeded episodes not at all."""
    from lerobot.envs.factory import make_env

    from lerobot_swinplus.game.episode_log import read_episode_logs

    cfg = AtariEnvConfig(max_episode_steps=30, episode_log_dir=str(tmp_path / "log"), snapshot_every=10)
    vec = make_env(cfg, n_envs=2)[cfg.type][0]
    pressed, rewards = [], []
    try:
        obs, _ = vec.reset(seed=[7, 8])
        first = obs["pixels"].copy()
        for t in range(31):  # the 31st step auto-resets both (unseeded: not logged)
            a = np.array([[t % 4], [(t + 1) % 4]], dtype=np.int64)
            obs, r, *_ = vec.step(a)
            if t < 30:
                pressed.append(a[:, 0])
                rewards.append(r)
    finally:
        vec.close()
    logs = read_episode_logs(tmp_path / "log")
    assert sorted(logs) == [7, 8]
    for i, seed in enumerate((7, 8)):
        log = logs[seed]
        assert log["actions"].tolist() == [int(p[i]) for p in pressed]
        assert log["score"] == pytest.approx(sum(float(r[i]) for r in rewards))
        assert log["snapshot_steps"].tolist() == [0, 10, 20, 30] and not log["finished"]
        assert np.array_equal(log["snapshots"][0], first[i]) and log["snapshots"].shape == (4, 210, 160, 3)
        # Ms. Pac-Man's intro: no life is lost in 30 decisions, and the RAM is the console's 128 bytes.
        assert log["lives"].shape == (30,) and len(set(log["lives"].tolist())) == 1 and log["lives"][0] > 0
        assert log["ram"].shape == (30, 128) and log["ram"].dtype == np.uint8
