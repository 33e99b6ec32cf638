"""What ended each life of a game, read from the env's episode log (`episode_log`).

In every game a life ends where ALE's `lives` drops. Other games get the lives, how long each lasted
and its points; Ms. Pac-Man's lives are also told apart by what the player did before the catch.

A life ends when a ghost catches the player; the question is what the player was doing then. The log's
RAM (never an input of the policy) gives the player's heading and whether anything moves, its rewards
give the points. For each life lost:

* the **catch** is the first decision of the frozen stretch (nothing that moves moves: the death
  animation) that ends where ALE's `lives` drops;
* the life is **stalled** when it scored nothing in the `STALL_DECISIONS` playable decisions before
  the catch: the player was walking corridors it had emptied, the failure that traces of its
  decisions showed (docs/quality.md). Frozen decisions do not count: the pause before a life's first
  move lasts ~29 decisions after a death and ~65 at the game's start, and nobody can score in it;
* else **dithering** when its heading reversed (up <-> down, left <-> right) at least
  `DITHER_REVERSALS` times in the `DITHER_DECISIONS` decisions before the catch;
* else **caught while scoring**.

A game ends with its last life, or at the env's step limit with lives left (`finished` False).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from .expert.mspacman_ram import MOVING_BYTES, PLAYER_HEADING

# 60 decisions = 4 s of play at 15 decisions per second (240 frames): far longer than a trip between
# two pellets of an uneaten corridor.
STALL_DECISIONS = 60
# 3 reversals in 20 decisions (1.3 s): back and forth, not one escape from a ghost.
DITHER_DECISIONS = 20
DITHER_REVERSALS = 3
CAUSES = ("stalled", "dithering", "caught while scoring")
# The one cause of games without a reading of their RAM.
LOST = "life lost"


def _reversals(heading: np.ndarray) -> np.ndarray:
    """`(T,)` bool: the heading (0 up, 1 right, 2 down, 3 left) turned 180 degrees at this decision."""
    turned = np.zeros(len(heading), bool)
    turned[1:] = (heading[1:].astype(int) - heading[:-1].astype(int)) % 4 == 2
    return turned


def lives_lost(log: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """One record per life lost in `log` (a `read_episode_logs` entry), from ALE's lives alone, for any
    game: `decision` (where `lives` drops), `lived` (decisions since the life began), `points` (scored
    in that life) and `cause` (`LOST`)."""
    lives, rewards = log["lives"].astype(int), log["rewards"]
    ends, start = [], 0
    for t in np.flatnonzero(np.diff(lives) < 0) + 1:
        ends.append(
            {
                "decision": int(t),
                "lived": int(t - start),
                "points": float(rewards[start:t].sum()),
                "cause": LOST,
            }
        )
        start = int(t)
    return ends


def life_ends(log: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """One record per life lost in `log` (a Ms. Pac-Man `read_episode_logs` entry with `lives` and `ram`).

    Each: `decision` (index of the catch), `lived` (decisions since the life began), `points`
    (scored in that life), `idle` (playable decisions, frozen ones left out, since the last points
    or the life's start), `reversals` (heading reversals in the `DITHER_DECISIONS` before the catch)
    and `cause` (one of `CAUSES`).
    """
    lives, ram, rewards = log["lives"].astype(int), log["ram"], log["rewards"]
    moving = ram[:, MOVING_BYTES]
    still = np.zeros(len(lives), bool)
    still[1:] = (moving[1:] == moving[:-1]).all(1)
    reversed_ = _reversals(ram[:, PLAYER_HEADING] & 3)
    scored = np.flatnonzero(rewards > 0)
    ends, start = [], 0
    for t in np.flatnonzero(np.diff(lives) < 0) + 1:  # `lives` is lower from decision t on
        catch = t
        while catch > start and still[catch - 1]:
            catch -= 1
        before = scored[(scored < catch) & (scored >= start)]
        since = int(before[-1]) if len(before) else start
        idle = int((~still[since:catch]).sum())
        turns = int(reversed_[max(start, catch - DITHER_DECISIONS) : catch].sum())
        if idle >= STALL_DECISIONS:
            cause = "stalled"
        elif turns >= DITHER_REVERSALS:
            cause = "dithering"
        else:
            cause = "caught while scoring"
        ends.append(
            {
                "decision": int(catch),
                "lived": int(catch - start),
                "points": float(rewards[start:catch].sum()),
                "idle": int(idle),
                "reversals": turns,
                "cause": cause,
            }
        )
        start = int(t)
    return ends


def summarise(logs: dict[int, dict[str, np.ndarray]], game: str = "mspacman") -> dict[str, Any] | None:
    """Life ends over every logged game: counts per cause, how the games ended, and per game the causes
    in order (`thresholds` None where the causes are ALE's lives alone, every game but Ms. Pac-Man's).
    None if no game is logged (or, for Ms. Pac-Man, none has RAM: logs written before it existed)."""
    pacman = game == "mspacman"
    games = {seed: log for seed, log in logs.items() if not pacman or ("ram" in log and len(log["ram"]))}
    if not games:
        return None
    causes = CAUSES if pacman else (LOST,)
    per_game = {seed: (life_ends if pacman else lives_lost)(log) for seed, log in sorted(games.items())}
    ends = [e for game in per_game.values() for e in game]
    counts = Counter(e["cause"] for e in ends)
    return {
        "games": len(games),
        "lives_lost": len(ends),
        "causes": {
            c: {
                "lives": counts[c],
                "median_lived": float(np.median([e["lived"] for e in ends if e["cause"] == c]))
                if counts[c]
                else None,
                "median_points": float(np.median([e["points"] for e in ends if e["cause"] == c]))
                if counts[c]
                else None,
            }
            for c in causes
        },
        "games_to_the_step_limit": sum(not bool(log["finished"]) for log in games.values()),
        "per_game": {int(s): [e["cause"] for e in game] for s, game in per_game.items()},
        "thresholds": {
            "stall_decisions": STALL_DECISIONS,
            "dither_decisions": DITHER_DECISIONS,
            "dither_reversals": DITHER_REVERSALS,
        }
        if pacman
        else None,
    }
