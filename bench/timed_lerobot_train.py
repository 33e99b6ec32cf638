"""`lerobot-train` with the time the training loop waits in `next(dataloader)` recorded.

    python bench/timed_lerobot_train.py WAITS.json <lerobot-train arguments>

lerobot's `data_s` is the whole span from `next(dl_iter)` through the uint8-to-float conversion and
the policy's preprocessor, which run in the main process. This wraps the loop's `cycle` (its only
source of batches) to time the wait for the loader alone, and writes the per-step seconds to
WAITS.json at exit. Nothing else changes: the same `main()`, arguments and environment.
"""

from __future__ import annotations

import atexit
import json
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import lerobot.scripts.lerobot_train as lerobot_train

waits: list[float] = []
_cycle = lerobot_train.cycle


def timed_cycle(iterable: Iterable) -> Iterator:
    batches = _cycle(iterable)
    while True:
        t = time.perf_counter()
        batch = next(batches)
        waits.append(time.perf_counter() - t)
        yield batch


if __name__ == "__main__":
    out = Path(sys.argv.pop(1))
    atexit.register(lambda: out.write_text(json.dumps(waits)))
    lerobot_train.cycle = timed_cycle
    sys.argv[0] = "lerobot-train"
    lerobot_train.main()
