"""The kept action set: which ALE action ids become which class index, and which are dropped.

An AGC row stores the button the human pressed, an id of ALE's full 18-action set. A game reads only
some parts of that press: ALE's minimal action set of the game (`agc_games.minimal_actions`) is the
list of presses that do different things in it. A press is made of three components, a vertical one
(UP / DOWN), a horizontal one (LEFT / RIGHT) and FIRE (`DOWNLEFTFIRE` = DOWN + LEFT + FIRE, `NOOP` =
none). A component that no press of the minimal set uses is one the game ignores: Space Invaders
never reads UP or DOWN, Ms. Pac-Man never reads FIRE. So is a diagonal (a vertical and a horizontal
component together) in a game whose minimal set has none: Q*bert and Video Pinball read a diagonal
stick as no direction at all (measured in ALE: from 200 states of random play each, a diagonal press
gave the RAM of NOOP over the next 8 frames in every one, its FIRE variant that of FIRE;
tests/test_agc_games.py replays this). Each of the 18 presses is labelled by this rule:

1. a press whose name is in the kept set is its own class (`kept`);
2. else the press **minus the components the game ignores** is its effect, its class if that is in
   the kept set (`mapped`): in Space Invaders `UPFIRE` -> `FIRE`, `UP` -> `NOOP`, `UPRIGHT` ->
   `RIGHT`, `DOWNLEFTFIRE` -> `LEFTFIRE`; in Q*bert `UPRIGHT` -> `NOOP`; in Ms. Pac-Man `UPFIRE` ->
   `UP`. The player's press did exactly that in the game, so the frame keeps its true label instead
   of being lost;
3. else, if that effect is a FIRE variant whose direction is kept, the direction (`mapped`; `FIRE`
   -> `NOOP`): the rule the converter always had for Ms. Pac-Man, where humans press FIRE by accident.
   It serves a game whose minimal set lacks the variant (Q*bert's `UPFIRE` -> `UP`, which ALE shows
   to be exact there; Video Pinball's `DOWNFIRE` -> `DOWN`, which differs from DOWN, NOOP and FIRE
   alike in 4 of 200 states), or a user's `--actions` without it;
4. else the frame is dropped (`dropped`), counted: what is left is a press the kept set cannot
   express, such as NOOP or a diagonal with the paper's four Ms. Pac-Man actions (Ms. Pac-Man moves
   diagonally, so its diagonals are real presses). There is no faithful way to map "up-left" onto one
   of UP or LEFT, or "no input" onto a direction, and the paper's Ms. Pac-Man dataset holds only
   frames labelled with its four actions (Table 2).

Without a game (`game_actions=None`) no component counts as ignored and rule 2 is rule 1, which is
the converter's rule before per-game sets. For Ms. Pac-Man, whose ignored component is FIRE, rule 2
strips exactly what rule 3 strips, so every set labels every press as that older rule did.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dataset_tools.agc_errors import AgcInputError
from dataset_tools.agc_layout import ALE_ACTION_IDS, ALE_ACTION_NAMES

DROPPED = -1
KEPT, MAPPED, DROP = "kept", "mapped", "dropped"
COMPONENTS = ("vertical", "horizontal", "fire", "diagonal")


def components(name: str) -> tuple[str, str, bool]:
    """`(vertical, horizontal, fire)` of an ALE action name: `DOWNLEFTFIRE` -> `("DOWN", "LEFT", True)`,
    `NOOP` -> `("", "", False)`."""
    fire = name.endswith("FIRE")
    rest = name.removesuffix("FIRE") if fire else name
    rest = "" if rest == "NOOP" else rest
    vertical = next((v for v in ("UP", "DOWN") if rest.startswith(v)), "")
    return vertical, rest[len(vertical) :], fire


def compose(vertical: str, horizontal: str, fire: bool) -> str:
    """The ALE action name of these components (the inverse of `components`)."""
    return (vertical + horizontal + ("FIRE" if fire else "")) or "NOOP"


def ignored_components(game_actions: Sequence[str]) -> frozenset[str]:
    """The components (of `COMPONENTS`) that no press of a game's minimal action set uses; `diagonal`
    is a vertical and a horizontal component in one press."""
    used = set()
    for name in game_actions:
        vertical, horizontal, fire = components(name)
        on = (vertical, horizontal, fire, vertical and horizontal)
        used |= {c for c, present in zip(COMPONENTS, on, strict=True) if present}
    return frozenset(COMPONENTS) - used


def effect(name: str, ignored: frozenset[str]) -> str:
    """The press `name` minus its `ignored` components: what the game does with it (a diagonal that the
    game ignores as such is no direction)."""
    vertical, horizontal, fire = components(name)
    vertical = "" if "vertical" in ignored else vertical
    horizontal = "" if "horizontal" in ignored else horizontal
    if vertical and horizontal and "diagonal" in ignored:
        vertical = horizontal = ""
    return compose(vertical, horizontal, fire and "fire" not in ignored)


class ActionSet:
    """A kept action set in class-index order, and the ALE id -> class index table (module docstring).

    Attributes:
        names: the kept ALE action names; `names[i]` is class `i`.
        ignored: the components the game ignores (empty without `game_actions`).
        table: `(18,)` int64, class index per ALE id, `DROPPED` (-1) for ids whose frame is dropped.
        rules: per ALE id, `KEPT` (its own class), `MAPPED` (another class) or `DROP`.
        mapped: `(18,)` bool, True for ALE ids labelled with a class other than their own name.
    """

    def __init__(self, names: Sequence[str], game_actions: Sequence[str] | None = None):
        names = [n.strip().upper() for n in names]
        if not names:
            raise AgcInputError("the action set is empty")
        unknown = [n for n in names if n not in ALE_ACTION_IDS]
        if unknown:
            raise AgcInputError(
                f"unknown action name(s) {', '.join(unknown)}; ALE names: {', '.join(ALE_ACTION_NAMES)}"
            )
        if len(set(names)) != len(names):
            raise AgcInputError(f"action set {','.join(names)} repeats a name")
        self.names: tuple[str, ...] = tuple(names)
        self.ignored = ignored_components(game_actions) if game_actions is not None else frozenset()
        index = {n: i for i, n in enumerate(names)}
        self.table = np.full(len(ALE_ACTION_NAMES), DROPPED, dtype=np.int64)
        rules = []
        for ale_id, name in enumerate(ALE_ACTION_NAMES):
            rest = effect(name, self.ignored)
            vertical, horizontal, fire = components(rest)
            direction = compose(vertical, horizontal, False) if fire else None
            if name in index:
                self.table[ale_id], rule = index[name], KEPT
            elif rest in index:
                self.table[ale_id], rule = index[rest], MAPPED
            elif direction in index:
                self.table[ale_id], rule = index[direction], MAPPED
            else:
                rule = DROP
            rules.append(rule)
        self.rules: tuple[str, ...] = tuple(rules)
        self.mapped = np.array([r == MAPPED for r in rules], dtype=bool)

    def __len__(self) -> int:
        return len(self.names)

    def label(self, ale_id: int) -> str | None:
        """The class name a press is labelled with, None where its frame is dropped."""
        cls = int(self.table[ale_id])
        return None if cls == DROPPED else self.names[cls]

    def map(self, ale_actions: np.ndarray) -> np.ndarray:
        """Class indices for `(n,)` ALE ids: `(n,)` int64, `DROPPED` where the frame is dropped."""
        return self.table[ale_actions]
