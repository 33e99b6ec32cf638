"""Play whole episodes with the expert or a random agent, under the `atari` env's protocol.

Both agents act through `AtariEnv` with the same arguments lerobot-eval's `--env.*` fields give it
(ALE v5: frameskip 4, sticky actions 0.25, up to 108,000 frames), and episode `k` of an evaluation is
`reset(seed=start_seed + k)` like lerobot-eval's, so their scores sit next to the policy's on the same
seeds.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from dataset_tools.agc_layout import PAPER_ACTIONS

from ..envs.atari_env import AtariEnv
from .planner import DEFAULT_DANGER_RADIUS, DEFAULT_DEPTH, DEFAULT_SHALLOW_DEPTH, LookaheadPlanner


@dataclass(frozen=True)
class Decision:
    """One decision: the screen seen, the class pressed and what followed.

    `screen` is `(210, 160, 3)` uint8 RGB, captured before `action` was applied.
    """

    screen: np.ndarray
    action: int
    ale_action: int
    reward: float
    terminated: bool
    truncated: bool
    lives: int


def make_env(**env_kwargs: Any) -> AtariEnv:
    """An `AtariEnv` for Ms. Pac-Man with the paper's four actions unless told otherwise."""
    env_kwargs.setdefault("task", "MsPacman-v5")
    env_kwargs.setdefault("action_names", PAPER_ACTIONS)
    if tuple(env_kwargs["action_names"]) != PAPER_ACTIONS:
        raise ValueError(f"the expert presses {PAPER_ACTIONS} only, got {env_kwargs['action_names']}")
    return AtariEnv(**env_kwargs)


def run_episode(
    env: AtariEnv, act: Callable[[AtariEnv, np.ndarray], int], seed: int, max_steps: int | None = None
) -> Iterator[Decision]:
    """Reset with `seed` and yield every decision until the game ends or `max_steps` were taken.

    The last decision of an episode cut by `max_steps` has `truncated=True`, like the env's TimeLimit.
    """
    obs, _ = env.reset(seed=seed)
    screen = obs["pixels"]
    steps = 0
    while max_steps is None or steps < max_steps:
        action = act(env, screen)
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        truncated = truncated or (max_steps is not None and steps >= max_steps and not terminated)
        yield Decision(screen, action, info["ale_action"], reward, terminated, truncated, int(info["lives"]))
        if terminated or truncated:
            return
        screen = obs["pixels"]


def expert_actor(planner: LookaheadPlanner) -> Callable[[AtariEnv, np.ndarray], int]:
    """An `act(env, screen)` that asks the planner, using the env's own emulator for look-ahead."""
    planner.reset()
    return lambda env, screen: planner.choose(env.ale, screen)


def random_actor(seed: int) -> Callable[[AtariEnv, np.ndarray], int]:
    """An `act(env, screen)` pressing one of the env's classes uniformly at random."""
    rng = np.random.default_rng(seed)
    return lambda env, screen: int(rng.integers(env.action_space.n))


def _summarise(decisions: Iterator[Decision], seed: int) -> dict[str, Any]:
    start = time.perf_counter()
    score, length, terminated = 0.0, 0, False
    for d in decisions:
        score += d.reward
        length += 1
        terminated = d.terminated
    return {
        "seed": seed,
        "score": score,
        "length": length,
        "terminated": terminated,
        "seconds": time.perf_counter() - start,
    }


def play_expert_episode(
    seed: int,
    max_episode_steps: int | None = None,
    depth: int = DEFAULT_DEPTH,
    shallow_depth: int = DEFAULT_SHALLOW_DEPTH,
    danger_radius: int = DEFAULT_DANGER_RADIUS,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """One expert episode: `{"seed", "score", "length", "terminated", "seconds"}`.

    Args:
        seed: `reset(seed=seed)`, as lerobot-eval seeds its episodes (`--seed` + episode index).
        max_episode_steps: cut after this many decisions, like `--env.max_episode_steps` (None: until
            game over or ALE's 108,000-frame cap).
        depth, shallow_depth, danger_radius: see `LookaheadPlanner` (lower = faster, weaker).
        env_kwargs: `AtariEnv` arguments, e.g. `repeat_action_probability`, `frameskip`.
    """
    env = make_env(**env_kwargs)
    planner = LookaheadPlanner(
        depth=depth,
        shallow_depth=shallow_depth,
        danger_radius=danger_radius,
        frameskip=env_kwargs.get("frameskip", 4),
    )
    try:
        return _summarise(run_episode(env, expert_actor(planner), seed, max_episode_steps), seed)
    finally:
        env.close()


def play_random_episode(seed: int, max_episode_steps: int | None = None, **env_kwargs: Any) -> dict[str, Any]:
    """One uniformly random episode over the four actions (seeded by `seed`), same summary as the expert's."""
    env = make_env(**env_kwargs)
    try:
        return _summarise(run_episode(env, random_actor(seed), seed, max_episode_steps), seed)
    finally:
        env.close()
