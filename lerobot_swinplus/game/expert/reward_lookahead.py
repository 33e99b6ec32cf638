"""A look-ahead expert for games whose rewards can be looked ahead for: Space Invaders, Q*bert and Video
Pinball (the AGC games other than Ms. Pac-Man, which has its own planner, and Montezuma's Revenge,
whose rewards are too far apart for any short look-ahead).

Each decision restores the real emulator's state into a private ALE (same ROM, no sticky actions, so
a rollout is a function of the state) and rolls out every class of the game's action set, holding
the press for `hold` decisions. A rollout's value is

    sum over its decisions t of DISCOUNT**t * reward_t   -   LIFE_PENALTY  if a life was lost (or the game)

and the label is the press with the highest value (in Q*bert the press lasts one decision, then NOOP
holds: `LookaheadSettings.press`). A press whose rollout ends in the same emulator RAM
with the same value as a press before it in the action set (ALE's order: NOOP, FIRE, then the moves,
then the moves with FIRE) had that press's effect, and is labelled as that press: at Space Invaders'
left wall LEFTFIRE is FIRE. (Labelled by the last press instead, the expert held LEFTFIRE at the wall
for 377 decisions of one recorded episode, and the policy trained on it pressed LEFTFIRE in 60 % of
its decisions and drifted left.) Other exact ties (no reward and no death in reach, the common case)
follow the game's `LookaheadSettings.ties`: the last press (fewer label changes for the same play), a
seeded random draw, or the first press in ALE's order (NOOP: a board where nothing matters gets one
label). Nothing here reads RAM beyond ALE's `lives()`: the planner knows the game only through its
score and its lives.

Waiting boards (`LookaheadSettings.wait_horizon`): where every press ties at zero and NOOP held for
the longer horizon scores nothing too, the game waits for a sequence of presses (Video Pinball's
launch: DOWN pulls the plunger, then a FIRE press lets it go). There every pair of presses, each pressed
once and then NOOP, is rolled out over that horizon; the best pair that scores is played: its first
press now, its second at the next decision if the first led where the rollout said (after a search
that finds none, the next `hold` such boards are not searched: the ball rolls where nothing is in
reach). Stalled lives, in the same games: where no press scores within `hold` and some lose the life,
but no press that keeps it scores within the longer horizon (pressed once, then NOOP), the life is not
worth its penalty and every press counts as 0. A tilted Video Pinball table (nudged too often) scores
nothing more with that ball, and nudges kept it bouncing: 450 decisions at 300 points on seed 2003
before this rule.

Frozen boards: when one decision of each press leads to the same emulator RAM, no press can change
the game now (a death animation, a jump in flight, a level change); `choose` returns None there and
the recorder marks the decision frozen, so the converter drops it.

A rollout that ends on a frozen board is played on with NOOP until the game listens again: a hit in
Space Invaders freezes the inputs for ~33 decisions before the lives counter drops, so without the
play-on a rollout sees a death only if it holds its press that long (measured, docs/games.md: holding
for 40 decisions and no play-on, seeds 0 and 1 scored 2,490 and 2,505 in 1,500 decisions at ~60 ms a
decision; 24 decisions, 1,460 and 1,420 with a game over at ~1,170; 16 decisions with the play-on,
1,385 and 1,800, alive at 1,500, at ~43 ms). Holds: 16 decisions in every game.
"""

from __future__ import annotations

from dataclasses import dataclass

import ale_py
import numpy as np
from ale_py import roms

from dataset_tools.agc_games import default_actions, rom_id
from dataset_tools.agc_layout import ALE_ACTION_IDS

from .frozen import no_press_matters

# Larger than any reward a rollout can collect in these games: a lost life is never traded for points.
LIFE_PENALTY = 1_000_000.0
# Per decision: among equal rewards, the sooner one.
DISCOUNT = 0.98
# Decisions a frozen rollout end is played on for (longer than any death animation measured), and how
# often it checks whether the game listens again.
FROZEN_PLAYOUT = 60
FROZEN_CHECK_EVERY = 4
# Random tie-break among exactly equal values: far below every reward (the smallest is 5 points).
TIE_NOISE = 1e-4


TIES = ("last", "random", "first")


@dataclass(frozen=True)
class LookaheadSettings:
    """How far one game's rollouts look.

    Attributes:
        hold: decisions each press is held in its rollout.
        ties: where exact ties go (module docstring): `last` press, `random`, or the `first` in ALE's
            order.
        press: decisions of the rollout that press the action before NOOP takes over (None: all
            `hold`), for a game where a press starts a move that holding repeats (a jump in Q*bert).
        wait_horizon: decisions of a waiting board's pair rollouts and of the stalled-life test (None:
            neither).
    """

    hold: int
    ties: str = "last"
    press: int | None = None
    wait_horizon: int | None = None

    def __post_init__(self) -> None:
        if self.hold < 1:
            raise ValueError(f"hold must be >= 1, got {self.hold}")
        if self.ties not in TIES:
            raise ValueError(f"ties must be one of {TIES}, got {self.ties!r}")
        if self.press is not None and not 1 <= self.press <= self.hold:
            raise ValueError(f"press must be in [1, hold={self.hold}], got {self.press}")
        if self.wait_horizon is not None and self.wait_horizon <= self.hold:
            raise ValueError(f"wait_horizon must exceed hold={self.hold}, got {self.wait_horizon}")


# Video Pinball gives ties to the first press (NOOP), so that its labels say where a press matters: broken
# at random, 78 % of its labels were coin flips among seven classes, and the policy trained on them
# pressed NOOP everywhere. Its launch is a press pair (DOWN, then a FIRE press) and a tilted table
# stalls the ball, so it searches waiting boards and lets stalled lives go. Validation seeds
# 2000-2003, score after 500 decisions (docs/games.md): random ties 13,402, 12,600, 2,703, 7,006;
# first-press ties with the pair search 8,710, 13,015, 18,304, 300 (tilted at decision ~45 and kept
# bouncing); with the stalled-life rule too 8,710, 13,015, 18,304, 3,307; the same without nudges
# (never pressing UPFIRE, RIGHTFIRE, LEFTFIRE) 6,004, 2,308, 3,309, 3,409; stalled lives let go and a
# pair's second press only where its first led (adopted) 18,907, 13,015, 18,304, 3,307.
# Q*bert presses once and then waits: a held direction repeats its jump, off the pyramid within a few, so
# every move but NOOP looked deadly and the expert waited (NOOP: 86 % of its training labels, and its
# policy's presses). Validation seeds 2000-2003, score after 1,000 decisions (docs/games.md):
# held 550, 1,050, 5,825, 975; held with random ties 1,600, 1,500, 4,175, 650; pressed once 5,375,
# 2,375, 1,825, 1,775; pressed once with random ties (adopted) 5,450, 4,975 (game over at 934), 4,400
# (game over at 641), 1,425.
GAME_SETTINGS: dict[str, LookaheadSettings] = {
    "spaceinvaders": LookaheadSettings(hold=16),
    "qbert": LookaheadSettings(hold=16, ties="random", press=1),
    "pinball": LookaheadSettings(hold=16, ties="first", wait_horizon=60),
}


class RewardLookahead:
    """Chooses a class index of `default_actions(game)` from the real emulator's state.

    `same_effect` (`(n_actions,)` int) says, after each planned decision, which press each press was
    labelled as (module docstring).

    Args:
        game: an AGC game of `GAME_SETTINGS`.
        frameskip: emulator frames per decision (must match the real env).
        seed: seeds the tie-break draws (`reset(seed)` reseeds them per episode).
    """

    def __init__(self, game: str, frameskip: int = 4, seed: int = 0) -> None:
        if game not in GAME_SETTINGS:
            raise ValueError(f"no reward look-ahead for {game!r}; it serves {', '.join(GAME_SETTINGS)}")
        self.game, self.settings = game, GAME_SETTINGS[game]
        self.action_names = default_actions(game)
        self.ale = ale_py.ALEInterface()
        self.ale.setLoggerMode(ale_py.LoggerMode.Error)
        # No sticky actions: a rollout must be a function of the restored state only.
        self.ale.setFloat("repeat_action_probability", 0.0)
        self.ale.setInt("frame_skip", frameskip)
        self.ale.setInt("random_seed", 0)
        self.ale.loadROM(roms.get_rom_path(rom_id(game)))
        self._actions = [ale_py.Action(ALE_ACTION_IDS[name]) for name in self.action_names]
        self._discounts = DISCOUNT ** np.arange(max(self.settings.hold, self.settings.wait_horizon or 0))
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Start of an episode: forget the last press; reseed the tie-breaks."""
        self._last = 0
        # A waiting board's second press, and the RAM its first press was to lead to: it is played only
        # there (a sticky first frame, or another agent's press under DAgger, leads elsewhere: plan again).
        self._next: tuple[int, bytes] | None = None
        self._skip_search = 0  # decisions left without a pair search, after one that found none
        self.same_effect = np.arange(len(self._actions))
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def choose(self, real_ale: ale_py.ALEInterface, screen: np.ndarray | None = None) -> int | None:
        """The class index to press now, or None when no press can change the game.

        Args:
            real_ale: the emulator of the game being played (its state is cloned, not changed).
            screen: unused (the interface of the Ms. Pac-Man planner, which reads the maze from it).
        """
        if self._next is not None:
            (second, expected), self._next = self._next, None
            if real_ale.getRAM().tobytes() == expected:
                self._last = second
                return second
        values = self.press_values(real_ale)
        if values is None:
            return None
        if self.settings.wait_horizon and values.max() == 0:
            if not values.any() and (pair := self._waiting_pair(real_ale)):
                self._last, second = pair
                self.ale.restoreState(real_ale.cloneState())
                self.ale.act(self._actions[self._last])
                self._next = (second, self.ale.getRAM().tobytes())
                return self._last
            if values.min() < 0 and self._stalled(real_ale, values):
                values[values < 0] = 0.0  # a life that can score nothing is not worth clinging to
        if self.settings.ties == "last":
            values[self.same_effect[self._last]] += TIE_NOISE  # wins exact ties, loses to any reward
        if self.settings.ties != "first":  # else argmax keeps the first of equal values
            values += TIE_NOISE * self._rng.random(len(values)) / 2
        values[self.same_effect != np.arange(len(values))] = -np.inf  # a press with another's effect
        self._last = int(np.argmax(values))
        return self._last

    def press_values(self, real_ale: ale_py.ALEInterface) -> np.ndarray | None:
        """`(n_actions,)` float64: each press's rollout value (module docstring), before the
        tie-breaks; None on a frozen board. Sets `same_effect[k]`: the first press whose rollout
        ended like press k's (same RAM, same value), k itself if none."""
        state = real_ale.cloneState()
        if no_press_matters(self.ale, state, self._actions):
            return None
        lives = real_ale.lives()
        values, ends = np.zeros(len(self._actions)), {}
        self.same_effect = np.arange(len(self._actions))
        for k, action in enumerate(self._actions):
            values[k] = self._rollout_value(state, action, lives)
            end = (self.ale.getRAM().tobytes(), values[k])
            self.same_effect[k] = ends.setdefault(end, k)
        return values

    def _waiting_pair(self, real_ale: ale_py.ALEInterface) -> tuple[int, int] | None:
        """On a board where every press ties at zero: None if NOOP held for `wait_horizon` decisions
        scores (the game moves on by itself) or no pair scores; else the best-valued pair `(first,
        second)` of class indices, each pressed once and then NOOP (the first such pair in ALE's order
        among equals). The first press runs over the presses of distinct effect (`same_effect`)."""
        if self._skip_search:
            self._skip_search -= 1
            return None
        state, lives = real_ale.cloneState(), real_ale.lives()
        horizon = self.settings.wait_horizon
        if self._sequence_value(state, [], horizon, lives) != (0.0, False):
            return None
        best, pair = 0.0, None
        for first in np.unique(self.same_effect):
            for second in range(len(self._actions)):
                presses = [self._actions[first], self._actions[second]]
                value, lost = self._sequence_value(state, presses, horizon, lives)
                if not lost and value > best:
                    best, pair = value, (int(first), second)
        if (
            pair is None
        ):  # the ball rolls where nothing scores soon: a search per decision would find the same
            self._skip_search = self.settings.hold
        return pair

    def _stalled(self, real_ale: ale_py.ALEInterface, values: np.ndarray) -> bool:
        """Whether no press that keeps the life now (`values` 0) scores within `wait_horizon` when
        pressed once, then NOOP: the life can only be kept, not played (a tilted Video Pinball table,
        where the flippers are dead and nudges keep the ball bouncing forever)."""
        state, lives = real_ale.cloneState(), real_ale.lives()
        for k in np.flatnonzero(values == 0):
            value, lost = self._sequence_value(state, [self._actions[k]], self.settings.wait_horizon, lives)
            if value > 0 and not lost:
                return False
        return True

    def _sequence_value(
        self, state: ale_py.ALEState, presses: list[ale_py.Action], decisions: int, lives: int
    ) -> tuple[float, bool]:
        """The discounted reward of `presses` (one decision each), then NOOP, over `decisions` from
        `state`, and whether a life was lost (the rollout stops there); on `self.ale`, which it leaves
        where it ended."""
        ale = self.ale
        ale.restoreState(state)
        value = 0.0
        for t in range(decisions):
            value += self._discounts[t] * ale.act(presses[t] if t < len(presses) else self._actions[0])
            if self._lost_life(lives):
                return value, True
        return value, False

    def _rollout_value(self, state: ale_py.ALEState, action: ale_py.Action, lives: int) -> float:
        ale = self.ale
        press = self.settings.hold if self.settings.press is None else self.settings.press
        value, lost = self._sequence_value(state, [action] * press, self.settings.hold, lives)
        if lost:
            return value - LIFE_PENALTY
        # A rollout that ends where no press matters may be inside a death animation whose lives counter
        # drops only later (Space Invaders': ~33 decisions): play on until the game listens again.
        # The test plays a decision of some presses: the rollout goes on from (and ends in) the state
        # it tested, so that `press_values` compares the rollouts' own ends.
        for t in range(FROZEN_PLAYOUT):
            if t % FROZEN_CHECK_EVERY == 0:
                here = ale.cloneState()
                listens = not no_press_matters(ale, here, self._actions)
                ale.restoreState(here)
                if listens:
                    break
            ale.act(self._actions[0])
            if self._lost_life(lives):
                return value - LIFE_PENALTY
        return value

    def _lost_life(self, lives: int) -> bool:
        return self.ale.lives() < lives or self.ale.game_over()
