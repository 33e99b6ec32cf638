"""Where Ms. Pac-Man (Atari 2600, ALE `ms_pacman`) keeps its state in the 128-byte RAM.

Measured against the screen with ale-py 0.12 (see docs/env_and_expert.md): the player's sprite is the
8x10 box whose top-left pixel is `(x - 12, y + 1)` for RAM `(x, y)`; the ghosts use the same offsets.
"""

from __future__ import annotations

import numpy as np

PLAYER_X, PLAYER_Y = 10, 16
GHOST_X = (6, 7, 8, 9)
GHOST_Y = (12, 13, 14, 15)
# Frightened timer: 62 when a power pill is eaten, minus 1 every 8 frames, 0 when ghosts hunt.
FRIGHT_TIMER = 116
# The player's heading: 0 up, 1 right, 2 down, 3 left.
PLAYER_HEADING = 56

# Pixel offsets from RAM coordinates to the centre of the 8x10 sprite.
SPRITE_DX, SPRITE_DY = -8.5, 5.5

# Everything that moves: a frozen tuple for several frames means a death animation (or a pause).
MOVING_BYTES = np.array((PLAYER_X, PLAYER_Y, *GHOST_X, *GHOST_Y), dtype=np.intp)

# RAM heading -> index into the paper's (UP, RIGHT, LEFT, DOWN).
HEADING_TO_PAPER = {0: 0, 1: 1, 2: 3, 3: 2}


def player_xy(ram: np.ndarray) -> tuple[float, float]:
    """The player's sprite centre in screen pixels `(x, y)`."""
    return float(ram[PLAYER_X]) + SPRITE_DX, float(ram[PLAYER_Y]) + SPRITE_DY


def ghosts_xy(ram: np.ndarray) -> list[tuple[float, float]]:
    """The four ghosts' sprite centres in screen pixels."""
    return [
        (float(ram[gx]) + SPRITE_DX, float(ram[gy]) + SPRITE_DY)
        for gx, gy in zip(GHOST_X, GHOST_Y, strict=True)
    ]
