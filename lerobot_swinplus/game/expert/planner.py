"""A look-ahead Ms. Pac-Man expert that presses only UP, RIGHT, LEFT or DOWN.

Each decision restores the real emulator's state into a private ALE (same ROM, no sticky actions, so
a rollout is a deterministic function of the state) and rolls out each of the four directions for a
few decisions, holding the button (the game turns at the next opening, so "hold RIGHT" means "go
right at the first chance"). A rollout's value is

    reward in the rollout                      (pellets 10, power pills 50, ghosts 200+, fruit)
    - DEATH_PENALTY     if the player died     (everything froze, or a life was lost)
    - STALL_PENALTY     if the player ended where it started (the button held it against a wall)
    - PELLET_WEIGHT * maze distance from where the rollout ends to the nearest pellet left
    - GHOST_PENALTY * (3 - d) for a hunting ghost d <= 2 slots away at the end
    - TERRITORY_WEIGHT * (slots short of TERRITORY_SAFE that the player reaches before every ghost)
    + CHASE_BONUS / (1 + d) for the nearest ghost while they are frightened

Reward dominates the pellet distance (PELLET_WEIGHT * 40 < 10) so eating is never traded for a
better position. The maze graph comes from the screen (`maze.py`), positions from RAM
(`mspacman_ram.py`).

Every decision is planned afresh from the state it is given: nothing of an earlier choice is reused,
so the planner labels states that another agent (a policy under DAgger, exploration noise) reached
exactly as it would label its own. The only memory is the previous state's moving objects, which
makes the frozen-board test cheap.

Frozen boards: when nothing moved since the previous decision and one decision of each of the four
buttons leads to the same emulator RAM, no action can change the game (the intro, a death animation,
the pause after a ghost is eaten, a level change). `choose` returns None there: a recorder writes
NOOP, which `agc-to-lerobot` drops, so such frames never become training frames with arbitrary labels.

Ties: the current heading gets HEADING_BONUS (equal choices are labelled the way the player moves),
other exact ties are broken by a seeded random draw (`seed`), so two episodes part ways at the first
choice that does not matter to the planner.

Speed: DEPTH decisions per rollout when a ghost is within DANGER_RADIUS slots, SHALLOW_DEPTH
otherwise; no rollout for a button that points into walls all along the reachable path.
"""

from __future__ import annotations

import ale_py
import numpy as np
from ale_py import roms

from dataset_tools.agc_layout import ALE_ACTION_IDS, PAPER_ACTIONS

from . import mspacman_ram as ram_map
from .frozen import no_press_matters
from .maze import UNREACHABLE, MazeGraph, slot_of

# The look-ahead, measured in full games (docs/env_and_expert.md, "Measurements"). Decisions per rollout
# with a ghost near: 3 is the fastest setting measured (seeds 0-3: mean 7,788, 2.6x the AGC human
# mean). 4 plays much longer games (18,866) and a policy learns less from it: a depth-4 teacher, its
# games cut to the same number of frames, trained policies that scored -755.9 +- 315.1 against this
# one over six paired training seeds (docs/quality.md rows 69-69e).
DEPTH = 3
# Decisions per rollout with no ghost near: 2 reach the next slot along most paths, so the held heading
# and the way out differ. One did not: with it (and a held-choice cache, since removed) the player stood
# still in 38-45 % of the decisions, pinned against walls for up to 240.
SHALLOW_DEPTH = 2
# Maze slots within which a ghost counts as near. 3 halved the mean score of the first planner (3,750
# against 8,214 at 4 on seeds 0-9); 5 scored no more at depth 4 (18,064 against 18,866 on seeds 0-3)
# and took ~15 % longer per decision.
DANGER_RADIUS = 4
DEATH_PENALTY = 10_000.0
# Larger than any pellet-distance difference (PELLET_WEIGHT * PELLET_DISTANCE_CAP), smaller than the
# ghost terms: standing against a wall is never a way to wait for pellets, but can beat a ghost.
STALL_PENALTY = 20.0
PELLET_WEIGHT = 0.2
PELLET_DISTANCE_CAP = 40
GHOST_PENALTY = 100.0
CHASE_BONUS = 60.0
# Fewer slots than this reachable ahead of every ghost costs TERRITORY_WEIGHT per missing slot.
TERRITORY_SAFE = 12
TERRITORY_WEIGHT = 30.0
# Fright-timer ticks (8 frames each) below which frightened ghosts are treated as hunting again.
FRIGHT_MARGIN = 12
# Decisions with nothing moving after which a rollout counts as a death.
FROZEN_DECISIONS = 3
# Tie-break bonus for keeping the current heading, so equal choices label the way the player moves.
HEADING_BONUS = 0.01
# Random tie-break among the other exactly equal values: far below every term above.
TIE_NOISE = 1e-4
# The opposite of each paper action (UP, RIGHT, LEFT, DOWN).
REVERSE = (3, 2, 1, 0)


class LookaheadPlanner:
    """Chooses a paper action index (0 UP, 1 RIGHT, 2 LEFT, 3 DOWN) from the real emulator's state.

    Args:
        frameskip: emulator frames per decision (must match the real env).
        seed: seeds the tie-break draws (`reset(seed)` reseeds them per episode).
    """

    def __init__(self, frameskip: int = 4, seed: int = 0) -> None:
        self.ale = ale_py.ALEInterface()
        self.ale.setLoggerMode(ale_py.LoggerMode.Error)
        # No sticky actions: a rollout must be a function of the restored state only.
        self.ale.setFloat("repeat_action_probability", 0.0)
        self.ale.setInt("frame_skip", frameskip)
        self.ale.setInt("random_seed", 0)
        self.ale.loadROM(roms.get_rom_path("ms_pacman"))
        self._actions = [ale_py.Action(ALE_ACTION_IDS[name]) for name in PAPER_ACTIONS]
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Start of an episode: forget the maze and the previous state; reseed the tie-breaks."""
        self._maze: MazeGraph | None = None
        self._maze_colour = b""
        self._n_pellets = 0
        self._previous_moving: bytes | None = None
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def choose(self, real_ale: ale_py.ALEInterface, screen: np.ndarray) -> int | None:
        """The paper action index to press now, or None when no action can change the game.

        Args:
            real_ale: the emulator of the game being played (its state is cloned, not changed).
            screen: its current `(210, 160, 3)` uint8 RGB screen.
        """
        found = self.press_values(real_ale, screen)
        if found is None:
            return None
        values, heading = found
        values[heading] += HEADING_BONUS
        values += TIE_NOISE * self._rng.random(len(values))
        return int(np.argmax(values))

    def press_values(
        self, real_ale: ale_py.ALEInterface, screen: np.ndarray
    ) -> tuple[np.ndarray, int] | None:
        """The rollout value of each press and the heading's paper index, before `choose` adds the
        heading bonus and the tie-breaks; None when no action can change the game.

        Returns `(n_actions,)` values, -inf for a press not tried (into walls all along the path, its
        rollout would repeat the heading's). Call once per decision, in order: it remembers the state
        to tell a frozen board. Each rollout looks DEPTH decisions ahead near a ghost, SHALLOW_DEPTH
        elsewhere.
        """
        ram = real_ale.getRAM()
        moving = ram[ram_map.MOVING_BYTES].tobytes()
        # The first state of an episode has no predecessor: test it like a still one.
        still = self._previous_moving is None or moving == self._previous_moving
        self._previous_moving = moving
        state = real_ale.cloneState()
        if still and no_press_matters(self.ale, state, self._actions):
            return None
        maze = self._maze_for(screen)
        slot = slot_of(*ram_map.player_xy(ram))
        depth = DEPTH if self._ghost_near(maze, ram, slot) else SHALLOW_DEPTH
        heading = ram_map.HEADING_TO_PAPER.get(int(ram[ram_map.PLAYER_HEADING]), 0)
        lives = real_ale.lives()
        start_xy = (int(ram[ram_map.PLAYER_X]), int(ram[ram_map.PLAYER_Y]))
        values = np.full(len(self._actions), -np.inf)
        for a in self._useful_actions(maze, slot, heading, depth):
            values[a] = self._rollout_value(maze, state, a, depth, lives, start_xy)
        return values, heading

    @staticmethod
    def _useful_actions(maze: MazeGraph, slot: int, heading: int, depth: int) -> list[int]:
        """Actions whose rollout can differ from holding the heading.

        A button pointing into a wall is ignored by the game, which keeps moving along the heading: its
        rollout would repeat the heading's unless an opening that way lies on the path within reach (about
        one slot per two decisions). The heading and its reverse are always tried.
        """
        useful = {heading, REVERSE[heading]}
        here = slot
        for _ in range(1 + depth // 2):
            useful.update(int(a) for a in np.flatnonzero(maze.moves[here] >= 0))
            here = int(maze.moves[here, heading])
            if here < 0:
                break
        return sorted(useful)

    def _maze_for(self, screen: np.ndarray) -> MazeGraph:
        """The maze graph, rebuilt when the wall colour changes or the pellets are refilled (new level)."""
        colour = screen[1, 80].tobytes()
        n_pellets = len(self._maze.pellets(screen)) if self._maze is not None else 0
        if self._maze is None or colour != self._maze_colour or n_pellets > self._n_pellets + 20:
            self._maze, self._maze_colour = MazeGraph(screen), colour
            n_pellets = len(self._maze.pellets(screen))
        self._n_pellets = n_pellets
        return self._maze

    def _ghost_near(self, maze: MazeGraph, ram: np.ndarray, player: int) -> bool:
        """Whether any ghost is within DANGER_RADIUS slots (frightened ones count: they may recover)."""
        return any(maze.dist[player, slot_of(x, y)] <= DANGER_RADIUS for x, y in ram_map.ghosts_xy(ram))

    def _rollout_value(
        self,
        maze: MazeGraph,
        state: ale_py.ALEState,
        action: int,
        depth: int,
        lives: int,
        start_xy: tuple[int, int],
    ) -> float:
        ale = self.ale
        ale.restoreState(state)
        reward, frozen, died = 0.0, 0, False
        previous = ale.getRAM()[ram_map.MOVING_BYTES].tobytes()
        big_reward_at = -10
        for step in range(depth):
            r = ale.act(self._actions[action])
            reward += r
            if r >= 200:
                big_reward_at = step  # eating a ghost pauses the game: not a death
            now = ale.getRAM()[ram_map.MOVING_BYTES].tobytes()
            frozen = frozen + 1 if now == previous else 0
            previous = now
            if ale.lives() < lives or (
                frozen >= FROZEN_DECISIONS and step - big_reward_at > FROZEN_DECISIONS + 1
            ):
                died = True
                break
        ram = ale.getRAM()
        stalled = not died and (int(ram[ram_map.PLAYER_X]), int(ram[ram_map.PLAYER_Y])) == start_xy
        return (
            reward
            - DEATH_PENALTY * died
            - STALL_PENALTY * stalled
            + self._position_value(maze, ram, ale.getScreenRGB())
        )

    @staticmethod
    def _position_value(maze: MazeGraph, ram: np.ndarray, screen: np.ndarray) -> float:
        """Heuristic value of where a rollout ended: near pellets, away from (or onto) ghosts."""
        player = slot_of(*ram_map.player_xy(ram))
        pellets = maze.pellets(screen)
        value = 0.0
        if len(pellets):
            value -= PELLET_WEIGHT * min(int(maze.dist[player, pellets].min()), PELLET_DISTANCE_CAP)
        ghosts = [slot_of(x, y) for x, y in ram_map.ghosts_xy(ram)]
        ghost_d = maze.dist[player, ghosts]
        if int(ram[ram_map.FRIGHT_TIMER]) > FRIGHT_MARGIN:
            nearest = int(ghost_d.min())
            if nearest < UNREACHABLE:
                value += CHASE_BONUS / (1 + nearest)
            return value
        value -= float(sum(GHOST_PENALTY * (3 - d) for d in ghost_d if d <= 2))
        # Territory: slots the player reaches before every ghost. Few of them = cornered, even when no
        # ghost is adjacent yet (a corridor with a ghost at each end).
        territory = int(np.count_nonzero(maze.dist[player] < maze.dist[ghosts].min(axis=0)))
        return value - TERRITORY_WEIGHT * max(0, TERRITORY_SAFE - territory)
