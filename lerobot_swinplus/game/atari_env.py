"""A gymnasium Atari env in the shape lerobot-eval expects, with actions chosen by name.

`gym_atari/<task>` wraps `gymnasium.make("ALE/<task>")` (ale-py) and changes two things:

* observations are `{"pixels": (210, 160, 3) uint8}` (lerobot maps `pixels` to `observation.image`);
* the action is a *class index* into `action_names` (default the paper's UP, RIGHT, LEFT, DOWN), not an
  index into ALE's action set. Index -> name -> the wrapped game's own action index, so a policy trained
  on a 4-way head drives the game correctly whatever numbering ALE uses for that game (Ms. Pac-Man's
  minimal set is NOOP, UP, RIGHT, LEFT, DOWN, ..., so class 2 = LEFT is env action 3 = ALE id 4).

The ALE v5 protocol is kept unless overridden: frameskip 4, sticky actions 0.25, episodes capped at
108,000 emulator frames; `reset(seed=s)` reseeds the emulator and the sticky-action RNG.

The observation is the pixel-wise maximum of a decision's last `max_pool_frames` emulator frames (the
DQN preprocessing of Mnih et al. 2015); the default, 1, is ALE v5's own observation, the last frame.
Ms. Pac-Man draws each ghost on only some frames, in no fixed period: with the last frame alone a ghost
can be missing from both frames a two-frame policy stacks (docs/env_and_expert.md). The game itself is
the same for every `max_pool_frames`: the emulator runs the same frames with the same presses.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import ale_py
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from dataset_tools.agc_layout import ALE_ACTION_IDS, PAPER_ACTIONS

from .episode_log import EpisodeLog

gym.register_envs(ale_py)

GYM_NAMESPACE = "gym_atari"
ENTRY_POINT = "lerobot_swinplus.game.atari_env:AtariEnv"
# ALE v5 caps an episode at 108,000 emulator frames (30 minutes of play at 60 Hz).
ALE_MAX_FRAMES = 108_000
# Emulator frames per decision (ALE v5), and 60 Hz / frameskip: one decision = one frame of an eval video.
DEFAULT_FRAMESKIP = 4
DEFAULT_FPS = 60 // DEFAULT_FRAMESKIP
# Emulator frames whose pixel-wise maximum is an observation (the module docstring). Pooling two
# measured +136 +- 101 over six paired training seeds, not separated: ALE v5's observation stays.
DEFAULT_MAX_POOL_FRAMES = 1


class AtariEnv(gym.Env):
    """An ALE game whose discrete action `k` presses the button named `action_names[k]`.

    Observation: `{"pixels": (210, 160, 3) uint8}` RGB screen, the pixel-wise maximum of the last
    `max_pool_frames` emulator frames of the action (after `reset`, the first frame).
    Action: a class index, as a python int, a numpy integer, or an int64 array of shape `(1,)` (what
    lerobot-eval sends each sub-env).
    Info: `lives`, `episode_frame_number`, `frame_number` (from ALE), `ale_action` (the ALE id of the
    full 18-action set that was pressed) and `is_success` (always False: score is the metric).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": DEFAULT_FPS}

    def __init__(
        self,
        task: str = "MsPacman-v5",
        action_names: Sequence[str] = PAPER_ACTIONS,
        frameskip: int = DEFAULT_FRAMESKIP,
        repeat_action_probability: float = 0.25,
        full_action_space: bool = False,
        max_num_frames_per_episode: int = ALE_MAX_FRAMES,
        obs_type: str = "pixels",
        render_mode: str | None = "rgb_array",
        fps: int = DEFAULT_FPS,
        episode_log_dir: str | Path | None = None,
        snapshot_every: int = 250,
        max_pool_frames: int = DEFAULT_MAX_POOL_FRAMES,
    ) -> None:
        if obs_type != "pixels":
            raise ValueError(f"obs_type must be 'pixels', got {obs_type!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        if not 1 <= max_pool_frames <= frameskip:
            raise ValueError(f"max_pool_frames must be in [1, frameskip={frameskip}], got {max_pool_frames}")
        self.task = task
        self.task_description = f"Play the Atari game {task.split('-')[0]} (ALE/{task})."
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": fps}
        self.frameskip, self.max_pool_frames = frameskip, max_pool_frames
        self._frames: deque[np.ndarray] = deque(maxlen=max_pool_frames)  # the last emulator frames
        self._ale_env = gym.make(
            f"ALE/{task}",
            frameskip=frameskip,
            repeat_action_probability=repeat_action_probability,
            full_action_space=full_action_space,
            max_num_frames_per_episode=max_num_frames_per_episode,
            obs_type="rgb",
            render_mode="rgb_array",
            disable_env_checker=True,
        )
        self.action_names: tuple[str, ...] = tuple(action_names)
        self.env_action_index: tuple[int, ...] = map_action_names(
            self.action_names, self.game_action_meanings()
        )
        # ALE ids of the full 18-action set (the ids AGC trajectories store), per class index.
        self.ale_action_ids: tuple[int, ...] = tuple(ALE_ACTION_IDS[n] for n in self.action_names)
        game_actions = self.ale.getLegalActionSet() if full_action_space else self.ale.getMinimalActionSet()
        self._presses = tuple(game_actions[i] for i in self.env_action_index)
        self.action_space = spaces.Discrete(len(self.action_names))
        if snapshot_every < 1:
            raise ValueError(f"snapshot_every must be >= 1, got {snapshot_every}")
        self.episode_log_dir = Path(episode_log_dir) if episode_log_dir else None
        self.snapshot_every = snapshot_every
        self._log: EpisodeLog | None = None
        screen_shape = self._ale_env.observation_space.shape
        self.observation_space = spaces.Dict(
            {"pixels": spaces.Box(low=0, high=255, shape=screen_shape, dtype=np.uint8)}
        )

    @property
    def ale(self) -> ale_py.ALEInterface:
        """The wrapped emulator (for `cloneState` / `restoreState` look-ahead and RAM reads)."""
        return self._ale_env.unwrapped.ale

    def game_action_meanings(self) -> list[str]:
        """Names of the wrapped game's own actions, indexed by its action number."""
        return list(self._ale_env.unwrapped.get_action_meanings())

    def class_index(self, action: Any) -> int:
        """The class index in an action given as an int, a numpy integer or a shape-(1,) int array."""
        arr = np.asarray(action)
        if arr.size != 1 or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"expected one integer class index, got {action!r}")
        k = int(arr.reshape(-1)[0])
        if not 0 <= k < len(self.action_names):
            raise ValueError(f"class index {k} out of range for action_names {list(self.action_names)}")
        return k

    def class_to_env_action(self, action: Any) -> int:
        """The wrapped game's own action number for a class index."""
        return self.env_action_index[self.class_index(action)]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self._save_log(finished=False)  # an episode cut by a TimeLimit outside this env
        screen, info = self._ale_env.reset(seed=seed, options=options)
        self._frames.clear()
        self._frames.append(screen)
        if self.episode_log_dir is not None and seed is not None:
            self._log = EpisodeLog(seed, self.snapshot_every)
            self._log.start(screen)
        return {"pixels": screen}, self._clean_info(info)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        k = self.class_index(action)
        ale, press, reward = self.ale, self._presses[k], 0.0
        # ale-py's own step (`ale_py.env.AtariEnv.step`: `frameskip` presses, then the game-over
        # checks), run here so that the decision's last frames can be pooled.
        first_kept = self.frameskip - self.max_pool_frames
        for i in range(self.frameskip):
            reward += ale.act(press)
            if i >= first_kept:
                self._frames.append(ale.getScreenRGB())
        terminated, truncated = ale.game_over(with_truncation=False), ale.game_truncated()
        screen = self._pooled()
        info = {
            "lives": ale.lives(),
            "episode_frame_number": ale.getEpisodeFrameNumber(),
            "frame_number": ale.getFrameNumber(),
        }
        info["ale_action"] = self.ale_action_ids[k]
        # A game has a score, not a success. Saying so explicitly matters: lerobot-eval 0.6.1 reads a
        # missing `is_success` as `bool([False, ...])`, i.e. a 100 % success rate.
        info["is_success"] = False
        if self._log is not None:
            self._log.add(k, float(reward), screen, int(info.get("lives", 0)), self.ale.getRAM())
            if terminated or truncated:
                self._save_log(finished=bool(terminated))
        return {"pixels": screen}, float(reward), bool(terminated), bool(truncated), info

    def idle(self, frames: int) -> dict[str, np.ndarray]:
        """Press NOOP for `frames` single emulator frames (sticky actions apply); returns the observation.

        A no-op start of a random length shifts where the 4-frame decisions fall in the game's
        animation, so episodes differ from their first decision (the Ms. Pac-Man intro ignores every
        input, so no-op decisions alone would change nothing).
        """
        if frames < 0:
            raise ValueError(f"frames must be >= 0, got {frames}")
        noop = ale_py.Action(ALE_ACTION_IDS["NOOP"])
        for _ in range(frames):
            self.ale.act(noop)
            self._frames.append(self.ale.getScreenRGB())
        return {"pixels": self._pooled()}

    def render(self) -> np.ndarray:
        """The emulator's last `(210, 160, 3)` uint8 RGB frame (not pooled: what a video shows)."""
        return self.ale.getScreenRGB()

    def observed_screen(self) -> np.ndarray:
        """The screen of the latest observation `(210, 160, 3)` uint8: the pooled frames (a new array)."""
        return self._pooled()

    def _pooled(self) -> np.ndarray:
        """The pixel-wise maximum of the kept frames `(210, 160, 3)` uint8 (a new array)."""
        frames = self._frames
        return frames[-1].copy() if len(frames) == 1 else np.maximum.reduce(frames)

    def close(self) -> None:
        self._save_log(finished=False)
        self._ale_env.close()

    def _save_log(self, finished: bool) -> None:
        if self._log is not None and self.episode_log_dir is not None:
            self._log.save(self.episode_log_dir, finished)
        self._log = None

    @staticmethod
    def _clean_info(info: dict[str, Any]) -> dict[str, Any]:
        # ALE's reset info carries a tuple of seeds; vector envs batch info values per key, so keep
        # only plain numbers.
        return {k: v for k, v in info.items() if isinstance(v, (int, float, np.integer, np.floating))}


def map_action_names(action_names: Sequence[str], game_meanings: Sequence[str]) -> tuple[int, ...]:
    """For each class name, the index of the game action with that name.

    Raises:
        ValueError: a name is unknown to ALE, repeated, or not in this game's action set (e.g. FIRE
            in Ms. Pac-Man's minimal set: pass `full_action_space=True`).
    """
    if len(action_names) == 0:
        raise ValueError("action_names is empty")
    if len(set(action_names)) != len(action_names):
        raise ValueError(f"action_names has duplicates: {list(action_names)}")
    unknown = [n for n in action_names if n not in ALE_ACTION_IDS]
    if unknown:
        raise ValueError(f"unknown ALE action names {unknown}; known: {list(ALE_ACTION_IDS)}")
    index = {name: k for k, name in enumerate(game_meanings)}
    missing = [n for n in action_names if n not in index]
    if missing:
        raise ValueError(
            f"actions {missing} are not in this game's action set {list(game_meanings)}; "
            "use full_action_space=True or other action_names"
        )
    return tuple(index[n] for n in action_names)


def ale_task_names() -> list[str]:
    """Every ALE task known to ale-py, e.g. 'MsPacman-v5' (registered as 'ALE/MsPacman-v5')."""
    return sorted(env_id.removeprefix("ALE/") for env_id in gym.registry if env_id.startswith("ALE/"))


def register_atari_envs(
    max_num_frames_per_episode: int = ALE_MAX_FRAMES, frameskip: int = DEFAULT_FRAMESKIP
) -> None:
    """Register `gym_atari/<task>` for every ALE task (idempotent).

    Registration must happen at import time: AsyncVectorEnv workers rebuild envs by id in fresh
    processes, and they only see ids registered by modules they import (unpickling the env config
    imports this package).
    """
    for task in ale_task_names():
        env_id = f"{GYM_NAMESPACE}/{task}"
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=ENTRY_POINT,
            # The default TimeLimit matches ALE's own frame cap; lerobot's config passes its own.
            max_episode_steps=max_num_frames_per_episode // frameskip,
            kwargs={"task": task},
            disable_env_checker=True,
        )


register_atari_envs()
