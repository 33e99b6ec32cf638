"""The Ms. Pac-Man planner with its press values kept, for the recorder's values file (`agc_values`).

`ValuedPlanner.choose` is the planner's own (the same presses, tie-breaks and games); it also keeps
`last_values`, the rollout value of every press before the tie-breaks, where a press that was not
tried (it points into walls all along the path, so the game holds the heading) gets the heading's
value. It lives apart from the planner so that the experts' code, which the baseline cache keys its
scores on (`baseline_key.SOURCE_PATTERNS`), is unchanged by what the recorder writes beside a game.
"""

from __future__ import annotations

import ale_py
import numpy as np

from .expert import LookaheadPlanner


class ValuedPlanner(LookaheadPlanner):
    """`LookaheadPlanner` that keeps `last_values`: `(4,)` float64 after each `choose`, None on a
    frozen board."""

    last_values: np.ndarray | None = None

    def press_values(
        self, real_ale: ale_py.ALEInterface, screen: np.ndarray
    ) -> tuple[np.ndarray, int] | None:
        found = super().press_values(real_ale, screen)
        if found is None:
            self.last_values = None
            return None
        values, heading = found
        # A copy: `choose` adds its tie-breaks to the array it is given.
        self.last_values = np.where(np.isfinite(values), values, values[heading])
        return found
