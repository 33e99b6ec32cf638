"""The frozen-board test both experts share: whether any press can change the game now."""

from __future__ import annotations

from collections.abc import Sequence

import ale_py


def no_press_matters(
    ale: ale_py.ALEInterface, state: ale_py.ALEState, actions: Sequence[ale_py.Action]
) -> bool:
    """Whether one decision of each of `actions` from `state` leads to the same emulator RAM (the game
    ignores its inputs now: a death animation, a jump in flight, a level change).

    Plays on `ale`, a private emulator of the same ROM, and stops at the first press whose RAM differs
    from the first's: most boards listen, and two decisions tell (Video Pinball's expert spent 38 % of
    its time in this test when it always played all nine).
    """
    ale.restoreState(state)
    ale.act(actions[0])
    first = ale.getRAM().tobytes()
    for action in actions[1:]:
        ale.restoreState(state)
        ale.act(action)
        if ale.getRAM().tobytes() != first:
            return False
    return True
