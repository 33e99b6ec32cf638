"""The random agent's and the expert's reference scores, reused rather than replayed when nothing that
determines them changed.

A baseline game is deterministic: `reset(seed=s)` reseeds the emulator and its sticky-action RNG, the
random agent draws from `default_rng(s)` and the expert breaks its ties with a generator seeded by `s`.
Its score is therefore a function of its key, and of nothing else:

* the agent (`random` or `expert`) and the seed;
* the game (`mspacman`, `spaceinvaders`, `qbert`, `pinball`) and its settings: the env's and the agent's arguments with every default filled in (so `{}` and
  `{"frameskip": 4}` are the same game), `max_episode_steps` included, but not `episode_log_dir` or
  `snapshot_every`, which only say where and how densely the env logs the game;
* the SHA-256 of every project source file an episode runs (`SOURCE_PATTERNS`);
* the versions of ale-py (the emulator and the ROMs it ships), gymnasium (the wrapper), numpy (the
  RNGs) and opencv (the expert reads the maze with it).

A score is looked up in two layers, in this order: the tables shipped in the package, one per game
(`baselines/<game>_v5.json`, rebuilt with `python -m lerobot_swinplus.game.baseline_cache --build
--game <game>`), then
the user cache, one JSON file per game in `$SWINPLUS_BASELINE_CACHE`, else
`$XDG_CACHE_HOME/lerobot_swinplus/baselines`, else `~/.cache/lerobot_swinplus/baselines`. A miss plays
the game and writes it to the user cache. Every entry keeps its key's parts beside what was measured
(score, episode length, whether the game ended, how often each action class was pressed), so a reader
sees what it was computed under, and the report can show a served game's action distribution, which
has no episode log.

A file that does not read as an entry for its key raises `BaselineCacheError` naming it. Entries are
written atomically (a temporary file, then `os.replace`), so such a file is not one this module left
half-written: it was damaged or edited by hand, and an edit may have changed a score. Replaying in
silence would hide that; the error says which file to delete to play the game again.
"""

from __future__ import annotations

import argparse
import functools
import importlib.resources
import json
import logging
import os
import sys
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import ale_py
from tqdm import tqdm

from . import expert
from .baseline_key import AGENTS, key_of, key_parts, play_function

logger = logging.getLogger("swinplus")

TABLES = "baselines"  # the shipped tables' folder in the package
CACHE_ENV = "SWINPLUS_BASELINE_CACHE"

# What the shipped table holds by default: the evaluation seeds of the main job (`--seed 1000
# --eval-episodes 30`) and of swinplus-table4 (`--seed 1000`, 3 training seeds x 10 episodes, spread).
DEFAULT_SEEDS = "1000-1029"

MEASURED = ("score", "length", "terminated", "action_counts")


class BaselineCacheError(ValueError):
    """A cache file that does not read as the entry it should hold."""


def quiet_emulator() -> None:
    """No emulator banner per baseline episode (ALE prints one for every env it makes)."""
    ale_py.ALEInterface.setLoggerMode(ale_py.LoggerMode.Error)


# ---- the two layers -----------------------------------------------------------------------------
def tables_dir() -> Path:
    """The folder of the tables shipped in the package."""
    return Path(str(importlib.resources.files("lerobot_swinplus.game") / TABLES))


def table_path(game: str = "mspacman") -> Path:
    """The table shipped in the package for `game`."""
    return tables_dir() / f"{game}_v5.json"


def cache_dir() -> Path:
    """The user cache: `$SWINPLUS_BASELINE_CACHE`, else under `$XDG_CACHE_HOME` or `~/.cache`."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "lerobot_swinplus" / "baselines"


def entry_path(agent: str, seed: int, key: str) -> Path:
    return cache_dir() / f"{agent}-seed{int(seed)}-{key}.json"


def _checked(entry: Any, where: Path, key: str | None = None) -> dict[str, Any]:
    """`entry` if it is a whole entry whose stored key is its parts' key (and `key`, when given)."""
    if not isinstance(entry, dict):
        raise BaselineCacheError(f"{where}: an entry is not a JSON object; delete the file to replay")
    missing = [f for f in ("key", "agent", "seed", "env", "sources", "versions", *MEASURED) if f not in entry]
    if missing:
        raise BaselineCacheError(f"{where}: entry without {missing}; delete the file to replay the game")
    if not _well_formed(entry):
        raise BaselineCacheError(
            f"{where}: entry {entry['agent']} seed {entry['seed']} has malformed measurements (a number "
            "score, an int length, a bool terminated, int action counts adding up to the length); "
            "delete it to replay the game"
        )
    if key_of(entry) != entry["key"] or (key is not None and entry["key"] != key):
        raise BaselineCacheError(
            f"{where}: entry {entry['agent']} seed {entry['seed']} is not stored under the key of what it "
            "says it was computed with (edited by hand?); delete it to replay the game"
        )
    return entry


def _well_formed(entry: Mapping[str, Any]) -> bool:
    counts = entry["action_counts"]
    return (
        isinstance(entry["score"], int | float)
        and isinstance(entry["length"], int)
        and isinstance(entry["terminated"], bool)
        and isinstance(counts, list)
        and all(isinstance(c, int) for c in counts)
        and sum(counts) == entry["length"]
    )


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise BaselineCacheError(f"{path}: not a readable JSON cache file ({e}); delete it to replay") from e


def _table_entries(path: Path) -> list[dict[str, Any]]:
    table = _read_json(path)
    entries = table.get("entries") if isinstance(table, dict) else None
    if not isinstance(entries, list):
        raise BaselineCacheError(f"{path}: no `entries` list; rebuild it with --build")
    return [_checked(e, path) for e in entries]


@functools.cache
def shipped_table() -> dict[str, dict[str, Any]]:
    """The entries of every shipped table, by key (the game is part of the key; empty without tables)."""
    return {e["key"]: e for path in sorted(tables_dir().glob("*.json")) for e in _table_entries(path)}


def lookup(agent: str, seed: int, env_kwargs: Mapping[str, Any]) -> dict[str, Any] | None:
    """The stored entry of (agent, seed, game settings) under this installation's code and libraries,
    from the shipped table, else the user cache; None if neither has it."""
    key = key_of(key_parts(agent, seed, env_kwargs))
    if (entry := shipped_table().get(key)) is not None:
        return entry
    path = entry_path(agent, seed, key)
    if not path.is_file():
        return None
    return _checked(_read_json(path), path, key)


def missing(agent: str, seeds: Iterable[int], env_kwargs: Mapping[str, Any]) -> list[int]:
    """The seeds of `seeds` that no layer holds a score for (they must be played)."""
    return [s for s in seeds if lookup(agent, s, env_kwargs) is None]


def play(agent: str, seed: int, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Play the game (writing its episode log if `env_kwargs` names an `episode_log_dir`) and return it
    as an entry; stores nothing. A module-level function, so a process pool can run it."""
    summary = play_function(agent)(seed=seed, **env_kwargs)
    parts = key_parts(agent, seed, env_kwargs)
    return {
        "key": key_of(parts),
        **parts,
        "score": float(summary["score"]),
        "length": int(summary["length"]),
        "terminated": bool(summary["terminated"]),
        "action_counts": [int(c) for c in summary["action_counts"]],
    }


def store(entry: Mapping[str, Any]) -> Path | None:
    """Write `entry` to the user cache atomically (a temporary file in the same folder, then
    `os.replace`, so a reader never sees half a file). A cache that cannot be written is warned about
    and skipped: the score in hand is exact, only its reuse is lost."""
    path = entry_path(entry["agent"], entry["seed"], entry["key"])
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump(entry, f, indent=1, sort_keys=True)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as e:
        logger.warning("baseline cache: could not write %s (%s); the score is not kept", path, e)
        return None
    return path


def score(agent: str, seed: int, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The entry of (agent, seed, game settings): served from a layer, else played and stored."""
    if (entry := lookup(agent, seed, env_kwargs)) is not None:
        return entry
    entry = play(agent, seed, env_kwargs)
    store(entry)
    return entry


# ---- the shipped table --------------------------------------------------------------------------
def parse_seeds(text: str) -> list[int]:
    """`1000-1029,500` -> [1000, ..., 1029, 500] (ranges inclusive)."""
    seeds: list[int] = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        first, _, last = part.partition("-")
        seeds += range(int(first), int(last or first) + 1)
    return seeds


def _still_current(entry: Mapping[str, Any]) -> bool:
    """Whether `entry` was computed under this installation's code and libraries."""
    return key_of(key_parts(entry["agent"], entry["seed"], entry["env"])) == entry["key"]


def build_table(
    seeds: list[int], env_kwargs: Mapping[str, Any], path: Path, agents: Iterable[str] = AGENTS
) -> dict[str, Any]:
    """Write the table at `path` (atomically): its entries that are still current (same code and
    libraries; a stale one could never be served), and those of `agents` on `seeds` with `env_kwargs`,
    served from a layer or played (and stored in the user cache as they finish)."""
    quiet_emulator()
    old = _table_entries(path) if path.is_file() else []
    kept = {e["key"]: e for e in old if _still_current(e)}
    for agent in agents:
        for seed in tqdm(seeds, desc=f"{agent} agent", unit="game"):
            entry = score(agent, seed, env_kwargs)
            kept[entry["key"]] = entry
    entries = sorted(
        kept.values(), key=lambda e: (e["agent"], json.dumps(e["env"], sort_keys=True), e["seed"])
    )
    table = {
        "about": "Scores of the random agent and the expert, one entry per game, each with everything it "
        "depends on (lerobot_swinplus/game/baseline_cache.py). Rebuild: python -m lerobot_swinplus.game.baseline_cache "
        "--build",
        "entries": entries,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)
    shipped_table.cache_clear()
    return table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m lerobot_swinplus.game.baseline_cache",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--build",
        action="store_true",
        help="add the games of --agents on --seeds to the shipped table (served if known, else played) and "
        "drop its entries computed under other code or libraries",
    )
    parser.add_argument(
        "--seeds", default=DEFAULT_SEEDS, help=f"seeds, e.g. 1000-1029,2000 (default {DEFAULT_SEEDS})"
    )
    parser.add_argument("--agents", default=",".join(AGENTS), help="comma-separated subset of random,expert")
    parser.add_argument(
        "--game", default="mspacman", help=f"the game, one with an expert: {', '.join(expert.EXPERT_GAMES)}"
    )
    parser.add_argument(
        "--max-episode-steps",
        type=int,
        help="cap on decisions per game (default: full games, the main job's)",
    )
    parser.add_argument(
        "--output", type=Path, help="where to write the table (default: the package's for --game)"
    )
    args = parser.parse_args(argv)
    if not args.build:
        parser.print_help()
        return 0
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S")
    agents = [a for a in args.agents.split(",") if a]
    if args.game not in expert.EXPERT_GAMES:
        parser.error(
            f"--game {args.game}: no expert plays it; the games are {', '.join(expert.EXPERT_GAMES)}"
        )
    env = {"max_episode_steps": args.max_episode_steps} if args.max_episode_steps else {}
    if args.game != "mspacman":
        env["game"] = args.game
    path = args.output or table_path(args.game)
    table = build_table(parse_seeds(args.seeds), env, path, agents)
    for e in table["entries"]:
        cap = e["env"]["max_episode_steps"]
        print(
            f"{e['agent']} seed {e['seed']}"
            + (f" (cap {cap})" if cap else "")
            + f": score {e['score']:g}, {e['length']} decisions"
        )
    print(f"{len(table['entries'])} entries -> {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
