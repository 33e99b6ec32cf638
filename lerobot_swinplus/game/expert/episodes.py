"""Play whole episodes with the expert, a random agent, or any agent the expert labels.

Every agent acts through `AtariEnv` with the same arguments lerobot-eval's `--env.*` fields give it
(ALE v5: frameskip 4, sticky actions 0.25, up to 108,000 frames), and episode `k` of an evaluation is
`reset(seed=start_seed + k)` like lerobot-eval's, so their scores sit next to the policy's on the same
seeds.

An actor returns a `Choice` per decision: the class it presses, and the expert's label for the state
(which may differ from the press: exploration noise, or a policy acting under DAgger). A
label of None marks a frozen board, where no action changes the game.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from dataset_tools.agc_games import check_game, default_actions
from dataset_tools.agc_layout import AGC_GAMES

from ..atari_env import AtariEnv
from .planner import LookaheadPlanner
from .reward_lookahead import GAME_SETTINGS, RewardLookahead

EXPERT, NOISE, POLICY, RANDOM = "expert", "noise", "policy", "random"


@dataclass(frozen=True)
class Choice:
    """What an actor did at one decision.

    Attributes:
        action: the class index pressed in the env.
        label: the expert's choice for this state (a class index), None on a frozen board or when
            nobody labels (the random agent).
        actor: who chose `action`: `expert`, `noise` (a uniformly random press), `policy` or `random`.
    """

    action: int
    label: int | None
    actor: str


@dataclass(frozen=True)
class Decision:
    """One decision: the screen seen, the choice made and what followed.

    `screen` is `(210, 160, 3)` uint8 RGB, captured before `action` was applied.
    """

    screen: np.ndarray
    action: int
    label: int | None
    actor: str
    ale_action: int
    reward: float
    terminated: bool
    truncated: bool
    lives: int


Actor = Callable[[AtariEnv, np.ndarray], Choice]
Expert = LookaheadPlanner | RewardLookahead

# The games an expert plays: Ms. Pac-Man's maze planner and the reward look-ahead's games. Montezuma's
# Revenge has none (its rewards lie too far apart for a look-ahead): it trains from an AGC release.
EXPERT_GAMES = ("mspacman", *GAME_SETTINGS)


def game_task(game: str) -> str:
    """The ALE v5 task of an AGC game: `spaceinvaders` -> `SpaceInvaders-v5`."""
    check_game(game)
    return f"{AGC_GAMES[game]}-v5"


def make_env(game: str = "mspacman", **env_kwargs: Any) -> AtariEnv:
    """An `AtariEnv` of `game` with its dataset classes (`default_actions`), the ones its expert presses."""
    env_kwargs.setdefault("task", game_task(game))
    env_kwargs.setdefault("action_names", default_actions(game))
    if tuple(env_kwargs["action_names"]) != default_actions(game):
        raise ValueError(
            f"{game}'s expert presses {list(default_actions(game))}, got {list(env_kwargs['action_names'])}"
        )
    return AtariEnv(**env_kwargs)


def make_expert(game: str, frameskip: int = 4) -> Expert:
    """The expert of `game`: Ms. Pac-Man's planner, else the reward look-ahead; ValueError for a game
    without one, naming those that have one."""
    check_game(game)
    if game == "mspacman":
        return LookaheadPlanner(frameskip=frameskip)
    if game in GAME_SETTINGS:
        return RewardLookahead(game, frameskip=frameskip)
    raise ValueError(
        f"no expert plays {game} (its rewards lie too far apart for a look-ahead): train it from an AGC "
        f"release (--agc-root); experts play {', '.join(EXPERT_GAMES)}"
    )


def run_episode(
    env: AtariEnv, act: Actor, seed: int, max_steps: int | None = None, noop_frames: int = 0
) -> Iterator[Decision]:
    """Reset with `seed` and yield every decision until the game ends or `max_steps` were taken.

    `noop_frames` NOOP emulator frames follow the reset (a no-op start, see `AtariEnv.idle`). The last
    decision of an episode cut by `max_steps` has `truncated=True`, like the env's TimeLimit.
    """
    obs, _ = env.reset(seed=seed)
    if noop_frames:
        obs = env.idle(noop_frames)
    screen = obs["pixels"]
    steps = 0
    while max_steps is None or steps < max_steps:
        choice = act(env, screen)
        obs, reward, terminated, truncated, info = env.step(choice.action)
        steps += 1
        truncated = truncated or (max_steps is not None and steps >= max_steps and not terminated)
        yield Decision(
            screen,
            choice.action,
            choice.label,
            choice.actor,
            info["ale_action"],
            reward,
            terminated,
            truncated,
            int(info["lives"]),
        )
        if terminated or truncated:
            return
        screen = obs["pixels"]


def labelled_actor(
    planner: Expert,
    seed: int,
    other: Callable[[np.ndarray], int] | None = None,
    beta: float = 1.0,
    noise: float = 0.0,
) -> Actor:
    """An actor whose every state is labelled by a fresh planner decision.

    With probability `beta` the expert's label is pressed (on a frozen board, where there is no label,
    the last press is held), otherwise `other(screen)`'s class (a policy under DAgger). Whoever chose,
    with probability `noise` a uniformly random class is pressed instead (DART-style exploration: the
    states drift off the expert's path, the labels stay the expert's). `other` sees every screen, also
    when the expert acts, so a policy that stacks frames keeps its history.

    Args:
        planner: the expert; reset here with `seed`.
        seed: seeds the planner's tie-breaks and the draws of `beta` and `noise`.
        other: the class a second agent presses for a screen; required when `beta < 1`.
        beta: probability that the expert's label is pressed.
        noise: probability that a random class replaces the press.
    """
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {beta}")
    if not 0.0 <= noise <= 1.0:
        raise ValueError(f"noise must be in [0, 1], got {noise}")
    if beta < 1.0 and other is None:
        raise ValueError(f"beta={beta} < 1 needs another agent to act")
    planner.reset(seed)
    # Separate streams: the noise draws are the same whether or not a second agent takes part.
    beta_rng, noise_rng = np.random.default_rng([seed, 1]), np.random.default_rng([seed, 2])
    last = [0]

    def act(env: AtariEnv, screen: np.ndarray) -> Choice:
        # The Ms. Pac-Man planner reads the maze from the emulator's last frame, not from the (pooled)
        # observation, so its labels, and the expert's games, do not depend on `max_pool_frames`.
        label = planner.choose(env.ale, env.render())
        if other is not None and (other_action := other(screen)) is not None and beta_rng.random() >= beta:
            action, actor = other_action, POLICY
        else:
            action, actor = (last[0] if label is None else label), EXPERT
        if noise and noise_rng.random() < noise:
            action, actor = int(noise_rng.integers(env.action_space.n)), NOISE
        last[0] = action
        return Choice(action, label, actor)

    return act


def expert_actor(planner: Expert, seed: int = 0) -> Actor:
    """The expert alone: presses its own label (`labelled_actor` with `beta=1`, no noise)."""
    return labelled_actor(planner, seed)


def random_actor(seed: int) -> Actor:
    """Presses one of the env's classes uniformly at random; labels nothing."""
    rng = np.random.default_rng(seed)
    return lambda env, screen: Choice(int(rng.integers(env.action_space.n)), None, RANDOM)


def _summarise(decisions: Iterator[Decision], seed: int, n_actions: int) -> dict[str, Any]:
    start = time.perf_counter()
    score, length, terminated = 0.0, 0, False
    # How often each class was pressed: the report's action distribution of a game whose score is
    # reused from `baseline_cache` (and so has no episode log) comes from these counts.
    counts = [0] * n_actions
    for d in decisions:
        score += d.reward
        length += 1
        terminated = d.terminated
        counts[d.action] += 1
    return {
        "seed": seed,
        "score": score,
        "length": length,
        "terminated": terminated,
        "action_counts": counts,
        "seconds": time.perf_counter() - start,
    }


def play_expert_episode(
    seed: int,
    max_episode_steps: int | None = None,
    game: str = "mspacman",
    **env_kwargs: Any,
) -> dict[str, Any]:
    """One expert episode: `{"seed", "score", "length", "terminated", "action_counts", "seconds"}`
    (`action_counts[k]`: the decisions that pressed class k).

    Args:
        seed: `reset(seed=seed)`, as lerobot-eval seeds its episodes (`--seed` + episode index).
        max_episode_steps: cut after this many decisions, like `--env.max_episode_steps` (None: until
            game over or ALE's 108,000-frame cap).
        game: the AGC game (`EXPERT_GAMES`).
        env_kwargs: `AtariEnv` arguments, e.g. `repeat_action_probability`, `frameskip`.
    """
    planner = make_expert(game, frameskip=env_kwargs.get("frameskip", 4))
    env = make_env(game, **env_kwargs)
    try:
        actor = expert_actor(planner, seed)
        return _summarise(run_episode(env, actor, seed, max_episode_steps), seed, env.action_space.n)
    finally:
        env.close()


def play_random_episode(
    seed: int, max_episode_steps: int | None = None, game: str = "mspacman", **env_kwargs: Any
) -> dict[str, Any]:
    """One uniformly random episode over `game`'s dataset classes (seeded by `seed`), same summary as
    the expert's."""
    env = make_env(game, **env_kwargs)
    try:
        actor = random_actor(seed)
        return _summarise(run_episode(env, actor, seed, max_episode_steps), seed, env.action_space.n)
    finally:
        env.close()
