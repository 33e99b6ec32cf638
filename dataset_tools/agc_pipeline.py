"""Write planned episodes into a LeRobot dataset, decoding screens in a process pool.

The main process walks the episodes in order and writes each one as soon as all its screens are
back; `workers` spawned processes read, check and histogram the screens (`agc_screens`) a chunk
at a time. At most a few chunks per worker are in flight, so memory stays bounded however large
the release is.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dataset_tools.agc_episode import EpisodePlan
from dataset_tools.agc_layout import screens_dir
from dataset_tools.agc_screens import ChunkResult, ScreenChunk, init_worker, process_chunk
from dataset_tools.agc_values import VALUES_FEATURE
from dataset_tools.lerobot_episodes import ImageEpisodeWriter, VideoEpisodeWriter, agc_features

logger = logging.getLogger("agc-to-lerobot")

CHUNK_FRAMES = 64
IN_FLIGHT_PER_WORKER = 4


def default_workers() -> int:
    """All cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@dataclass
class WriteStats:
    screens_resized: int = 0
    screens_reencoded: int = 0


def _chunks(
    plans: Sequence[EpisodePlan],
    agc_root: Path,
    game: str,
    staging: Callable[[int, int], list[Path]] | None,
    recompress: int | None,
) -> Iterator[ScreenChunk]:
    for ep, plan in enumerate(plans):
        sdir = screens_dir(agc_root, game, plan.traj_id)
        dest = [str(p) for p in staging(ep, len(plan))] if staging is not None else None
        rows = plan.rows.tolist()
        for start in range(0, len(rows), CHUNK_FRAMES):
            frames = tuple(rows[start : start + CHUNK_FRAMES])
            yield ScreenChunk(
                episode=ep,
                start=start,
                paths=tuple(str(sdir / f"{k}.png") for k in frames),
                frames=frames,
                dest=None if dest is None else tuple(dest[start : start + CHUNK_FRAMES]),
                recompress=recompress,
            )


def _results(chunks: Iterator[ScreenChunk], workers: int) -> Iterator[ChunkResult]:
    """`process_chunk` over `chunks`, in order, in `workers` processes (0: in this process).

    If the workers cannot start or die (a caller whose `__main__` cannot be re-imported, e.g. code
    piped into `python -`, or a worker killed for memory), the remaining chunks are decoded here
    instead, with a warning: a `multiprocessing.Pool` would wait forever in that case.
    """
    if workers <= 0:
        yield from map(process_chunk, chunks)
        return
    pending: deque[tuple[ScreenChunk, Future]] = deque()
    # spawn, not fork: the parent has torch/arrow threads, and forking a threaded process is unsafe.
    pool = ProcessPoolExecutor(
        workers, mp_context=multiprocessing.get_context("spawn"), initializer=init_worker
    )
    try:
        for chunk in chunks:
            pending.append((chunk, pool.submit(process_chunk, chunk)))
            while len(pending) >= workers * IN_FLIGHT_PER_WORKER:
                result = pending[0][1].result()
                pending.popleft()
                yield result
        while pending:
            result = pending[0][1].result()
            pending.popleft()
            yield result
    except BrokenProcessPool as e:
        logger.warning("screen decode workers failed (%s); decoding in the main process instead", e)
    else:
        return
    finally:
        # On an error or Ctrl-C: drop queued chunks; running ones finish within a fraction of a second.
        pool.shutdown(wait=True, cancel_futures=True)
    yield from map(process_chunk, [c for c, _ in pending])
    yield from map(process_chunk, chunks)


def episode_columns(plan: EpisodePlan, values: bool = False) -> dict[str, np.ndarray]:
    """The non-image features of one episode, `(m,)` arrays in the features' dtypes, and with
    `values` the expert's `(m, n_classes)` values (`VALUES_FEATURE`)."""
    columns = {
        "action": plan.action.astype(np.int64),
        "next.reward": plan.reward.astype(np.float32),
        "next.done": plan.done.astype(bool),
        "agc_frame": plan.rows.astype(np.int64),
        "agc_action": plan.agc_action.astype(np.int64),
    }
    if values:
        assert plan.values is not None, "a dataset with values gets them for every episode"
        columns[VALUES_FEATURE] = plan.values.astype(np.float32)
    return columns


def write_episodes(
    plans: Sequence[EpisodePlan],
    *,
    agc_root: Path,
    game: str,
    root: Path,
    repo_id: str,
    fps: int,
    action_names: Sequence[str],
    values: bool = False,
    storage: str = "image",
    workers: int = 0,
    recompress: int | None = None,
    on_frames: Callable[[int], None] | None = None,
) -> WriteStats:
    """Write one episode per plan (in order) into a new dataset at `root`, then finalize it.

    Args:
        plans: non-empty episode plans; their screens are read from `agc_root`.
        values: write the plans' expert values as `VALUES_FEATURE` (every plan has them).
        storage: "image" (PNG bytes in parquet) or "video" (lerobot's video encoder).
        workers: decode processes, 0 to decode in this process.
        recompress: re-encode every screen at this PNG level instead of storing source bytes.
        on_frames: called with the number of frames done after each chunk (progress bar).
    """
    features = agc_features(action_names, storage, values)
    stats = WriteStats()
    task = game
    if storage == "video":
        vwriter = VideoEpisodeWriter(root, repo_id, fps, features)
        writer: ImageEpisodeWriter | VideoEpisodeWriter = vwriter
        staging: Callable[[int, int], list[Path]] | None = vwriter.staging_paths
    else:
        writer = ImageEpisodeWriter(root, repo_id, fps, features)
        staging = None
    try:
        ep_pngs: list[bytes] = []
        ep_hist = np.zeros((3, 256), dtype=np.int64)
        current = 0
        for res in _results(_chunks(plans, agc_root, game, staging, recompress), workers):
            assert res.episode == current, "chunks come back in order"
            stats.screens_resized += res.resized
            stats.screens_reencoded += res.reencoded
            ep_hist += res.hist
            n_done = (
                len(res.pngs) if res.pngs is not None else min(CHUNK_FRAMES, len(plans[current]) - res.start)
            )
            if res.pngs is not None:
                ep_pngs.extend(res.pngs)
            if on_frames is not None:
                on_frames(n_done)
            plan = plans[current]
            if res.start + n_done < len(plan):
                continue
            if isinstance(writer, ImageEpisodeWriter):
                writer.add_episode(task, episode_columns(plan, values), ep_pngs, ep_hist)
            else:
                writer.add_episode(task, episode_columns(plan, values), staging(current, len(plan)))
            ep_pngs, ep_hist, current = [], np.zeros((3, 256), dtype=np.int64), current + 1
        writer.finalize()
    except BaseException:
        writer.close()
        raise
    return stats
