"""Make termination signals unwind a CLI like Ctrl-C, so its cleanup (`finally`, `except`) runs."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


@contextmanager
def signals_raise_keyboard_interrupt(*signals: signal.Signals) -> Iterator[None]:
    """Within the block, each of `signals` raises KeyboardInterrupt; the old handlers come back after."""
    previous = {sig: signal.signal(sig, _raise_interrupt) for sig in signals}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
