"""The Ms. Pac-Man maze as a graph of pellet slots, read from one screen.

The 2600 maze is a 14 x 18 grid of slots: row `i` has its pellets at pixel rows `7 + 12 i` (2 px
tall), column `j` at pixel columns `COL_X[j]` (4 px wide; the two halves mirror each other around
x = 80). Walls have the colour of pixel (1, 80), the top border; pellets and power pills have the
walls' colour too and are told apart by size. Sprites can only hide wall pixels, never add them, and
the maze is left-right symmetric, so a wall seen on either side counts.

Distances are in slots (one slot = 8 px across, 12 px down); all-pairs distances are computed once per
maze layout (there are four mazes) and cached.
"""

from __future__ import annotations

from collections import deque

import cv2
import numpy as np

ROWS, COLS = 14, 18
# Left pixel of each column's pellet; the right half mirrors the left: COL_X[17 - j] = 156 - COL_X[j].
COL_X = np.array([8 + 8 * j for j in range(9)] + [84 + 8 * j for j in range(9)], dtype=np.intp)
# Top pixel row of each row's pellets.
ROW_Y = (7 + 12 * np.arange(ROWS)).astype(np.intp)
# Slot centres, for mapping sprite positions to slots.
COL_CX = COL_X + 1.5
ROW_CY = ROW_Y + 0.5
UNREACHABLE = 10_000
MAZE_BOTTOM = 172  # pixel rows below this are the score / lives bar
# Wall-coloured blobs at most this big are pellets (4x2) or power pills (4x7), not walls.
MAX_PELLET_AREA = 40


def wall_colour(screen: np.ndarray) -> np.ndarray:
    """The maze's wall colour: the top border (row 1) is wall in every maze."""
    return screen[1, 80]


def wall_mask(screen: np.ndarray) -> np.ndarray:
    """`(172, 160)` bool: maze walls, without pellets and power pills, robust to sprites.

    A sprite over a wall hides it on one side only, and the maze mirrors around x = 80, so a pixel is
    wall if it or its mirror image shows the wall colour.
    """
    colour = np.all(screen[:MAZE_BOTTOM] == wall_colour(screen), axis=-1).astype(np.uint8)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(colour, connectivity=4)
    small = stats[:, cv2.CC_STAT_AREA] <= MAX_PELLET_AREA
    small[0] = False  # label 0 is the background
    walls = colour.astype(bool) & ~small[labels]
    return walls | walls[:, ::-1]


class MazeGraph:
    """Slots, their links and all-pairs slot distances for the maze on `screen` (210x160x3 RGB)."""

    _cache: dict[bytes, np.ndarray] = {}

    def __init__(self, screen: np.ndarray) -> None:
        walls = wall_mask(screen)
        self.open = np.zeros((ROWS, COLS), dtype=bool)
        for i in range(ROWS):
            band = walls[2 + 12 * i : 14 + 12 * i]
            for j, x in enumerate(COL_X):
                self.open[i, j] = not band[:, x : x + 4].any()
        # Horizontal links: the pellet rows between two open slots are wall-free.
        self.h_link = np.zeros((ROWS, COLS - 1), dtype=bool)
        for i, y in enumerate(ROW_Y):
            for j in range(COLS - 1):
                span = walls[y : y + 2, COL_X[j] : COL_X[j + 1] + 4]
                self.h_link[i, j] = self.open[i, j] and self.open[i, j + 1] and not span.any()
        # Vertical links: the slot column is wall-free from one pellet row to the next.
        self.v_link = np.zeros((ROWS - 1, COLS), dtype=bool)
        for i in range(ROWS - 1):
            for j, x in enumerate(COL_X):
                span = walls[ROW_Y[i] : ROW_Y[i + 1] + 2, x : x + 4]
                self.v_link[i, j] = self.open[i, j] and self.open[i + 1, j] and not span.any()
        # Tunnels wrap a row from the left border to the right border.
        self.tunnel = np.array(
            [
                self.open[i, 0] and self.open[i, -1] and not walls[y : y + 2, : COL_X[0]].any()
                for i, y in enumerate(ROW_Y)
            ]
        )
        self.key = b"".join(a.tobytes() for a in (self.open, self.h_link, self.v_link, self.tunnel))
        if self.key not in MazeGraph._cache:
            MazeGraph._cache[self.key] = self._all_pairs()
        self.dist: np.ndarray = MazeGraph._cache[self.key]
        self.moves = self._moves()
        self.open_slots = np.flatnonzero(self.open)
        self._pellet_y = ROW_Y[self.open_slots // COLS]
        self._pellet_x = COL_X[self.open_slots % COLS] + 1

    def _moves(self) -> np.ndarray:
        """`(252, 4)` int: the slot one move away in each paper direction (UP, RIGHT, LEFT, DOWN), or -1."""
        moves = np.full((ROWS, COLS, 4), -1, dtype=np.int64)
        flat = np.arange(ROWS * COLS).reshape(ROWS, COLS)
        moves[1:, :, 0] = np.where(self.v_link, flat[:-1], -1)  # UP from row i + 1 to row i
        moves[:-1, :, 3] = np.where(self.v_link, flat[1:], -1)  # DOWN
        moves[:, :-1, 1] = np.where(self.h_link, flat[:, 1:], -1)  # RIGHT
        moves[:, 1:, 2] = np.where(self.h_link, flat[:, :-1], -1)  # LEFT
        moves[:, -1, 1] = np.where(self.tunnel, flat[:, 0], -1)  # through the tunnel
        moves[:, 0, 2] = np.where(self.tunnel, flat[:, -1], -1)
        return moves.reshape(ROWS * COLS, 4)

    def neighbours(self) -> list[list[int]]:
        """Adjacency lists over flat slot ids `i * COLS + j`."""
        adj: list[list[int]] = [[] for _ in range(ROWS * COLS)]
        for i, j in zip(*np.nonzero(self.h_link), strict=True):
            a, b = i * COLS + j, i * COLS + j + 1
            adj[a].append(b)
            adj[b].append(a)
        for i, j in zip(*np.nonzero(self.v_link), strict=True):
            a, b = i * COLS + j, (i + 1) * COLS + j
            adj[a].append(b)
            adj[b].append(a)
        for i in np.flatnonzero(self.tunnel):
            a, b = i * COLS, i * COLS + COLS - 1
            adj[a].append(b)
            adj[b].append(a)
        return adj

    def _all_pairs(self) -> np.ndarray:
        """`(252, 252)` int32 slot distances by breadth-first search (UNREACHABLE across walls)."""
        n = ROWS * COLS
        adj = self.neighbours()
        dist = np.full((n, n), UNREACHABLE, dtype=np.int32)
        for src in np.flatnonzero(self.open):
            row = dist[src]
            row[src] = 0
            queue = deque([src])
            while queue:
                u = queue.popleft()
                for v in adj[u]:
                    if row[v] == UNREACHABLE:
                        row[v] = row[u] + 1
                        queue.append(v)
        return dist

    def pellets(self, screen: np.ndarray) -> np.ndarray:
        """Flat ids of open slots that still show a pellet (or power pill) on `screen`."""
        present = np.all(screen[self._pellet_y, self._pellet_x] == wall_colour(screen), axis=-1)
        return self.open_slots[present]


def slot_of(x: float, y: float) -> int:
    """The flat id of the slot nearest to screen pixel `(x, y)` (a sprite centre)."""
    i = int(np.clip(round((y - ROW_CY[0]) / 12.0), 0, ROWS - 1))
    j = int(np.argmin(np.abs(COL_CX - x)))
    return i * COLS + j
