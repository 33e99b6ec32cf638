"""`game.worker_pool`: workers that end with their block, however it ends."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from lerobot_swinplus.game.worker_pool import worker_pool


def _slow_task(flags: str, k: int) -> int:
    """Marks its start, then works far longer than the test waits, then marks its end."""
    Path(flags, f"started_{k}").touch()
    time.sleep(30)
    Path(flags, f"done_{k}").touch()
    return k


def test_an_interrupted_block_ends_its_workers_and_starts_no_queued_task(tmp_path: Path) -> None:
    """KeyboardInterrupt (a SIGTERM the workers never saw) inside the block: the two running tasks are
    ended, not finished, and the three queued ones never start."""
    with pytest.raises(KeyboardInterrupt), worker_pool(2) as pool:
        futures = [pool.submit(_slow_task, str(tmp_path), k) for k in range(5)]
        while len(list(tmp_path.glob("started_*"))) < 2:
            time.sleep(0.05)
        raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["started_0", "started_1"]
    assert all(f.done() for f in futures)


def test_a_block_that_ends_normally_waits_for_every_task() -> None:
    with worker_pool(2) as pool:
        futures = [pool.submit(pow, 2, k) for k in range(4)]
    assert [f.result() for f in futures] == [1, 2, 4, 8]
