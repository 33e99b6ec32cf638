"""The five AGC games and their default action sets.

Without `--actions`, a game's dataset classes are the game's own minimal action set, read from ALE
(`ALEInterface.getMinimalActionSet()` of the game's ROM, names in ALE's order): the presses that do
different things in that game, so no frame of a press the game acts on is lost. Ms. Pac-Man is the
exception: it keeps the paper's four directions `UP, RIGHT, LEFT, DOWN` (Park & Sung 2023, Table 2),
the set this project's policy and env are built on.

| game (AGC folder) | ALE game | default action set |
|---|---|---|
| `mspacman` | MsPacman | UP, RIGHT, LEFT, DOWN (the paper's) |
| `spaceinvaders` | SpaceInvaders | NOOP, FIRE, RIGHT, LEFT, RIGHTFIRE, LEFTFIRE |
| `qbert` | Qbert | NOOP, FIRE, UP, RIGHT, LEFT, DOWN |
| `revenge` | MontezumaRevenge | all 18 |
| `pinball` | VideoPinball | NOOP, FIRE, UP, RIGHT, LEFT, DOWN, UPFIRE, RIGHTFIRE, LEFTFIRE |

The minimal set also tells `ActionSet` which parts of a press the game ignores (`agc_actions`).
"""

from __future__ import annotations

import functools
import re
from collections.abc import Sequence

from dataset_tools.agc_actions import ActionSet
from dataset_tools.agc_errors import AgcInputError
from dataset_tools.agc_layout import AGC_GAMES, ALE_ACTION_NAMES, PAPER_ACTIONS

# Games whose default set is not ALE's minimal set, and why: the paper's Table 2.
PAPER_GAMES: dict[str, tuple[str, ...]] = {"mspacman": PAPER_ACTIONS}


def check_game(game: str) -> None:
    """Refuse a game that is not one of the five AGC games, in one line listing them."""
    if game not in AGC_GAMES:
        raise AgcInputError(f"unknown game {game!r}: the AGC games are {', '.join(AGC_GAMES)}")


def rom_id(game: str) -> str:
    """ALE's ROM id of an AGC game: `mspacman` -> `ms_pacman` (from `AGC_GAMES`' `MsPacman`)."""
    check_game(game)
    return re.sub(r"(?<!^)(?=[A-Z])", "_", AGC_GAMES[game]).lower()


@functools.cache
def minimal_actions(game: str) -> tuple[str, ...]:
    """ALE's minimal action set of `game`, as ALE action names in ALE's order (queried once per process)."""
    import ale_py
    from ale_py import roms

    rom = roms.get_rom_path(rom_id(game))
    if rom is None:
        raise AgcInputError(f"ale-py has no ROM for {game} ({rom_id(game)}): its action set is unknown")
    ale_py.ALEInterface.setLoggerMode(ale_py.LoggerMode.Error)  # static: no banner on stderr
    ale = ale_py.ALEInterface()
    ale.loadROM(str(rom))
    return tuple(ALE_ACTION_NAMES[int(a.value)] for a in ale.getMinimalActionSet())


def default_actions(game: str) -> tuple[str, ...]:
    """The class names a game's dataset gets without `--actions` (module docstring)."""
    check_game(game)
    return PAPER_GAMES.get(game) or minimal_actions(game)


def game_action_set(game: str, names: Sequence[str] | None = None) -> ActionSet:
    """The `ActionSet` of `names` (default: `default_actions(game)`) under `game`'s ignored components."""
    return ActionSet(default_actions(game) if names is None else names, minimal_actions(game))
