"""The key of a baseline game: everything its score depends on (`baseline_cache`'s docstring lists
the parts), so that a stored score is served only for the same game under the same code and libraries."""

from __future__ import annotations

import functools
import hashlib
import importlib
import inspect
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dataset_tools.agc_games import default_actions

from . import expert
from .atari_env import AtariEnv

AGENTS = ("random", "expert")

# The project files whose code runs in a baseline episode, relative to the folder that holds the
# `lerobot_swinplus` and `dataset_tools` packages. These are the agents' modules and every project
# module they import (tests/test_baseline_cache.py checks that the imports stay inside this set). The
# package `__init__`s above them (`lerobot_swinplus/__init__.py`, `game/__init__.py` and the policy and
# env-config modules they import) only re-export and register names: hashing them would throw away
# every cached score whenever the policy's code changes, which cannot change a baseline's score.
SOURCE_PATTERNS = (
    "dataset_tools/agc_actions.py",
    "dataset_tools/agc_errors.py",
    "dataset_tools/agc_games.py",
    "dataset_tools/agc_layout.py",
    "lerobot_swinplus/game/atari_env.py",
    "lerobot_swinplus/game/episode_log.py",
    "lerobot_swinplus/game/expert/*.py",
)

# Arguments that change how a game is logged, or what a policy would see, not how these agents play it:
# the random agent reads no screen, and the expert reads the emulator's last frame, not the pooled one.
NOT_IN_KEY = frozenset({"episode_log_dir", "snapshot_every", "max_pool_frames"})

# The libraries whose behaviour a score depends on, by import name.
LIBRARIES = ("ale_py", "gymnasium", "numpy", "cv2")


def _code_root() -> Path:
    """The folder holding the `lerobot_swinplus` and `dataset_tools` packages (the repository in an
    editable install, site-packages otherwise)."""
    return Path(__file__).resolve().parents[2]


def source_files() -> list[str]:
    """The files of `SOURCE_PATTERNS`, relative to `_code_root()`, sorted."""
    root = _code_root()
    files = {p.relative_to(root).as_posix() for pattern in SOURCE_PATTERNS for p in root.glob(pattern)}
    return sorted(files)


@functools.cache
def source_hashes() -> dict[str, str]:
    """SHA-256 of each source file an episode runs, read once per process (when its first key is made):
    a process plays with the code it imported, so a file edited while it runs must not re-key its games."""
    root = _code_root()
    return {name: hashlib.sha256((root / name).read_bytes()).hexdigest() for name in source_files()}


@functools.cache
def library_versions() -> dict[str, str]:
    """The installed versions of `LIBRARIES`."""
    return {name: str(importlib.import_module(name).__version__) for name in LIBRARIES}


def play_function(agent: str) -> Any:
    if agent not in AGENTS:
        raise ValueError(f"agent must be one of {AGENTS}, got {agent!r}")
    # Looked up on the package at each call, so a test can count the games actually played.
    return expert.play_expert_episode if agent == "expert" else expert.play_random_episode


def game_settings(agent: str, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The arguments `agent`'s game is played with: the defaults of `AtariEnv` and of the agent's play
    function, overridden by `env_kwargs`, without `NOT_IN_KEY`; as JSON gives them back (lists for
    tuples), so a key computed now equals one read from a file."""
    settings: dict[str, Any] = {}
    for fn in (AtariEnv.__init__, play_function(agent)):
        for name, p in inspect.signature(fn).parameters.items():
            if p.default is not inspect.Parameter.empty and p.kind is not p.VAR_KEYWORD:
                settings[name] = p.default
    # The env's defaults are Ms. Pac-Man's: another game plays its own task and classes (`make_env`).
    game = env_kwargs.get("game", settings["game"])
    settings.update(task=expert.game_task(game), action_names=list(default_actions(game)))
    settings.update(env_kwargs)
    return json.loads(json.dumps({k: v for k, v in settings.items() if k not in NOT_IN_KEY}))


def key_parts(
    agent: str,
    seed: int,
    env_kwargs: Mapping[str, Any],
    sources: Mapping[str, str] | None = None,
    versions: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Everything a score depends on (the module docstring); `sources` / `versions` default to this
    installation's."""
    return {
        "agent": agent,
        "seed": int(seed),
        "env": game_settings(agent, env_kwargs),
        "sources": dict(source_hashes() if sources is None else sources),
        "versions": dict(library_versions() if versions is None else versions),
    }


def key_of(parts: Mapping[str, Any]) -> str:
    """SHA-256 of the parts as sorted, compact JSON."""
    text = json.dumps({k: parts[k] for k in ("agent", "seed", "env", "sources", "versions")}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()
