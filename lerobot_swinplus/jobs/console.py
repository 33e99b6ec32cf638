"""What the jobs print while they run: a line when a stage starts (its name, what it runs, its log
file), a live progress line read from the stage's log (training step, loss, ETA; a progress bar's
count) and a line when it ends (elapsed time and its key figure).

On a terminal the live line is redrawn in place every second; into a file or a pipe, or while
several stages run at once (swinplus-table4's cells side by side, whose redraws would overwrite each
other), it is printed every `HEARTBEAT_S` seconds, so no half minute passes without a line either way.
"""

from __future__ import annotations

import re
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

HEARTBEAT_S = 15.0
_TAIL_BYTES = 16_384


def shown(path: Path | str) -> str:
    """`path` as the console prints it: relative to the working directory when it lies under it (the
    `runs/main/logs/train.log` a user typed `--output runs/main` for), else as given."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def clock(seconds: float) -> str:
    """`m:ss` (or `h:mm:ss`) for a duration in seconds."""
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


# A tqdm bar as it lands in a log file: "desc:  40%|####      | 12/30 [01:02<01:33, 5.1s/it]".
_BAR = re.compile(r"(?:([^\r\n|]*?):\s*)?\d+%\|[^|\r\n]*\|\s*(\d+)/(\d+)\s*\[([^<\]\r\n]*)<([^,\]\r\n]*)")
_TRAIN = re.compile(r" step:(\S+) .*? loss:(-?[0-9.]+).* acc:([0-9.]+)")


def bar_progress(text: str) -> str | None:
    """The last tqdm bar in `text`: `desc n/total, eta m:ss`."""
    bars = _BAR.findall(text)
    if not bars:
        return None
    desc, n, total, _, eta = bars[-1]
    return f"{(desc.strip() + ' ') if desc.strip() else ''}{n}/{total}, eta {eta.strip()}"


def train_progress(text: str) -> str | None:
    """lerobot-train's log: its `Training` bar (step/total, eta) and the last logged loss and accuracy."""
    bar = bar_progress(text)
    rows = _TRAIN.findall(text)
    if rows:
        _, loss, acc = rows[-1]
        return f"{bar or 'Training'}, loss {float(loss):.3f}, acc {float(acc):.3f}"
    return bar


@dataclass(frozen=True)
class Games:
    """Games whose env logs each one as it ends (`envs.episode_log`: `directory/seed_<seed>.npz`).

    Attributes:
        name: who plays (`policy`).
        directory: where the env writes a finished game's log.
        total: the games to play.
        side_by_side: games played at once (lerobot-eval's batch size): a batch ends when its longest
            game does, so the pace is that of finished batches.
        paced_from_first: the games do not start with the stage (the expert plays after the random
            agent), so their pace is read between the first and the last finished game instead.
    """

    name: str
    directory: Path
    total: int
    side_by_side: int = 1
    paced_from_first: bool = False


def games_progress(*groups: Games, now: Callable[[], float] = time.time) -> Callable[[str], str | None]:
    """A `Stage` progress function that counts finished games instead of reading a bar from the log:
    `policy games 12/30, eta 1:05; expert games 3/30, eta 6:10`. The eta is elapsed x remaining /
    finished (in batches of `side_by_side`), from the stage's start (this call); "unknown" until a
    batch has finished, since a game's length cannot be told before it ends. (lerobot-eval's own
    bar counts steps against the 27,000-step bound of one game, not the games.) A group with nothing
    to play is left out."""
    t0 = now()

    def progress(text: str) -> str | None:
        shown_groups = [g for g in groups if g.total > 0]
        bar = _BAR.findall(text)
        parts = [_games_line(g, now() - t0, now(), bar[-1][1] if bar else None) for g in shown_groups]
        return "; ".join(parts) or None

    return progress


def _games_line(g: Games, elapsed: float, t: float, step: str | None) -> str:
    files = list(g.directory.glob("seed_*.npz")) if g.directory.is_dir() else []
    done = min(len(files), g.total)
    line = f"{g.name} games {done}/{g.total}"
    if done >= g.total:
        return line
    batch = max(1, min(g.side_by_side, g.total))
    if batch > 1:
        line += f" ({batch} at once" + (f", step {step})" if step is not None else ")")
    if g.paced_from_first:
        if done < 2:
            return f"{line}, eta unknown until two games have ended"
        times = sorted(f.stat().st_mtime for f in files)
        pace = (times[-1] - times[0]) / (done - 1)
        return f"{line}, eta {clock(max(0.0, pace * (g.total - done) - (t - times[-1])))}"
    finished = done // batch
    if finished == 0:
        if batch == 1:
            return f"{line}, eta unknown until a game has ended"
        if batch >= g.total:
            return f"{line}, eta unknown: all played at once"
        return f"{line}, eta unknown until the first {batch} have ended"
    remaining = -(-g.total // batch) - finished
    return f"{line}, eta {clock(elapsed * remaining / finished)}"


class Stage:
    """One stage on the console: `with Stage(...) as st: ...; st.done("figure")`. Stages may run in
    threads side by side; each prints its own start, heartbeat and end lines.

    Args:
        name: what the stage is called in the lines (`train round 0`).
        what: the command or work it runs (`lerobot-train, 2,300 steps`).
        log_file: where its full output goes (named on the start line), also what `progress` reads.
        progress: turns the tail of the log into the live line, or None (elapsed time only).
    """

    _running = 0
    _lock = threading.Lock()

    def __init__(
        self,
        name: str,
        what: str,
        log_file: Path | None = None,
        progress: Callable[[str], str | None] | None = None,
        stream: TextIO | None = None,
    ) -> None:
        self.name, self.what, self.log_file, self.progress = name, what, log_file, progress
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._summary: str | None = None
        self.t0 = time.perf_counter()

    def __enter__(self) -> Stage:
        log = f" (log: {shown(self.log_file)})" if self.log_file else ""
        self._print(f"> {self.name}: {self.what}{log}")
        with Stage._lock:
            Stage._running += 1
        self.t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()
        return self

    def done(self, summary: str) -> None:
        """The stage's key figure for its end line."""
        self._summary = summary

    def __exit__(self, exc_type, exc, tb) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        with Stage._lock:
            Stage._running -= 1
        elapsed = clock(time.perf_counter() - self.t0)
        if exc_type is None:
            self._print(f"= {self.name} done in {elapsed}" + (f": {self._summary}" if self._summary else ""))
        elif exc_type is KeyboardInterrupt:
            self._print(f"! {self.name} interrupted after {elapsed}")
        else:
            self._print(f"! {self.name} failed after {elapsed}")

    def _live(self) -> str:
        line = None
        if self.progress and self.log_file and self.log_file.exists():
            try:
                line = self.progress(self._read())
            except (OSError, ValueError):
                line = None
        return f"  {self.name}: {line or 'running'} ({clock(time.perf_counter() - self.t0)} elapsed)"

    def _read(self) -> str:
        with open(self.log_file, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - _TAIL_BYTES))
            return f.read().decode("utf-8", "replace")

    def _watch(self) -> None:
        last = time.perf_counter()
        while not self._stop.wait(1.0):
            if self.tty and Stage._running == 1:
                self.stream.write("\r\033[K" + self._live()[:200])
                self.stream.flush()
            elif time.perf_counter() - last >= HEARTBEAT_S:
                self._print(self._live())
                last = time.perf_counter()

    def _print(self, line: str) -> None:
        # Clear a redrawn live line first, so a printed line never lands on its tail.
        with Stage._lock:
            self.stream.write(("\r\033[K" if self.tty else "") + f"{time.strftime('%H:%M:%S')} {line}\n")
            self.stream.flush()
