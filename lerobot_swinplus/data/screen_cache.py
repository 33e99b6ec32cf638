"""Decoded screens in a memory-mapped file beside a LeRobot dataset, read by training instead of PNGs.

A LeRobot dataset stores each image frame as a PNG inside its parquet files, and every sample that
lerobot-train draws decodes one PNG per stacked frame and one for the current row: 2.4 ms a sample
for the default job's two frames, on the loader worker's core, beside the training step. The cache
decodes each screen once. An Atari screen holds few colours (52 in the default job's Ms. Pac-Man
screens, 157 in Q*bert's, pooled over two frames), so a screen is kept as one byte per pixel, an
index into the dataset's palette: 33.6 KB a 210 x 160 screen. A dataset with more than 256 colours
is kept as raw RGB, three bytes per pixel.

    <root>.screens/       beside the dataset root, not inside it (`push_to_hub` uploads the root)
      manifest.json       the dataset's fingerprint, the frame count, each image key's shape and palette
      <image key>.bin     (frames, H, W) palette indices or (frames, H, W, 3) RGB, uint8, by `index`

The fingerprint is every data file's relative path, size and modification time, and the bytes of
meta/info.json: a dataset rewritten in place, or copied without its times, gets a new cache. The
cache is built under a temporary name and renamed into place, under a lock on the root, so
concurrent trainings on one dataset build it once and a reader never sees half a cache. It is never
required: `open_cache` returns None for a missing or stale one, and `cached_items` then reads the
PNGs as lerobot does.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import os
import shutil
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq
from tqdm import tqdm

logger = logging.getLogger(__name__)

FORMAT = 1
MAX_PALETTE = 256


class KeyScreens:
    """One image key's screens: `codes` (frames, H, W) indices into `palette` (colours, 3) uint8, or
    `codes` (frames, H, W, 3) RGB with `palette` None."""

    def __init__(self, codes: np.ndarray, palette: np.ndarray | None) -> None:
        self.codes, self.palette = codes, palette
        if palette is not None:
            # One 256-entry table per channel, for OpenCV's LUT (5x NumPy's take here).
            full = np.zeros((256, 3), np.uint8)
            full[: len(palette)] = palette
            self._tables = {
                True: [np.ascontiguousarray(full[:, c]) for c in range(3)],
                False: [full[:, c].astype(np.float32) / np.float32(255) for c in range(3)],
            }

    def frames(self, indices: list[int], as_uint8: bool = False) -> np.ndarray:
        """`(len(indices), 3, H, W)`: float32 in [0, 1], equal to lerobot's decoding of the PNGs
        (torchvision's `ToTensor`: the byte divided by 255 in float32), or the bytes with `as_uint8`."""
        codes = self.codes[indices]
        if self.palette is None:
            rgb = codes.transpose(0, 3, 1, 2)
            return np.ascontiguousarray(rgb) if as_uint8 else rgb.astype(np.float32) / np.float32(255)
        tables = self._tables[as_uint8]
        out = np.empty((len(indices), 3, *codes.shape[1:]), tables[0].dtype)
        for t, frame in enumerate(codes):
            for c, table in enumerate(tables):
                cv2.LUT(frame, table, dst=out[t, c])
        return out


def cache_dir(root: Path) -> Path:
    return root.parent / f"{root.name}.screens"


def image_keys(root: Path) -> list[str]:
    """The dataset's features stored as images (not video), from meta/info.json."""
    features = json.loads((root / "meta" / "info.json").read_text())["features"]
    return [key for key, feature in features.items() if feature["dtype"] == "image"]


def fingerprint(root: Path) -> str:
    """A digest of the dataset's data files (relative path, size, modification time) and info.json."""
    h = hashlib.sha256((root / "meta" / "info.json").read_bytes())
    for path in sorted((root / "data").rglob("*.parquet")):
        st = path.stat()
        h.update(f"{path.relative_to(root)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


def open_cache(root: Path, keys: list[str]) -> dict[str, KeyScreens] | None:
    """The cache of `keys` for the dataset at `root`, memory-mapped read-only; None when missing,
    stale (another fingerprint) or without one of `keys`."""
    folder = cache_dir(root)
    try:
        manifest = json.loads((folder / "manifest.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    if manifest.get("format") != FORMAT or manifest.get("fingerprint") != fingerprint(root):
        return None
    if not set(keys) <= set(manifest["keys"]):
        return None
    out = {}
    for key in keys:
        entry = manifest["keys"][key]
        shape = (manifest["frames"], *entry["shape"])
        codes = np.memmap(folder / entry["file"], np.uint8, "r", shape=shape)
        palette = None if entry["palette"] is None else np.asarray(entry["palette"], np.uint8)
        out[key] = KeyScreens(codes, palette)
    return out


def ensure(root: Path, keys: list[str], progress: bool = True) -> dict[str, KeyScreens] | None:
    """The cache of `keys` for `root`, built first if missing or stale (with a progress bar unless
    `progress` is False); None (with a warning) where it cannot be built: a screen that is not
    (H, W, 3) as info.json says, `index` values that are not 0..frames-1, too little disk space, or
    a folder that cannot be written."""
    root = Path(root)
    if (found := open_cache(root, keys)) is not None:
        return found
    with _lock(root):
        if (found := open_cache(root, keys)) is not None:  # built by another process meanwhile
            return found
        try:
            build(root, keys, progress)
        except (UncacheableError, OSError) as e:  # OSError: a folder we may not write beside, say
            logger.warning(f"screen cache for {root}: {e}; training reads the PNGs")
            return None
    return open_cache(root, keys)


class UncacheableError(Exception):
    """The dataset cannot be cached (the reason in the message); reading it without a cache works."""


class _TooManyColoursError(Exception):
    pass


def build(root: Path, keys: list[str], progress: bool = True) -> Path:
    """Decode every screen of `keys` once into `cache_dir(root)`, replacing a stale cache."""
    info = json.loads((root / "meta" / "info.json").read_text())
    frames = int(info["total_frames"])
    shapes = {key: tuple(info["features"][key]["shape"]) for key in keys}
    for key, shape in shapes.items():
        if len(shape) != 3 or shape[2] != 3:
            raise UncacheableError(f"`{key}` has shape {list(shape)}, not (H, W, 3)")
    need = frames * sum(int(np.prod(s)) for s in shapes.values())
    free = shutil.disk_usage(root.parent).free
    if need > 0.9 * free:
        raise UncacheableError(
            f"it needs up to {need / 1e9:.1f} GB and the disk has {free / 1e9:.1f} GB free"
        )
    final = cache_dir(root)
    tmp = final.with_name(f"{final.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    t0 = time.perf_counter()
    try:
        entries = {}
        for key in keys:
            try:
                entries[key] = _build_key(root, key, frames, shapes[key], tmp, True, progress)
            except _TooManyColoursError:
                entries[key] = _build_key(root, key, frames, shapes[key], tmp, False, progress)
        manifest = {"format": FORMAT, "fingerprint": fingerprint(root), "frames": frames, "keys": entries}
        (tmp / "manifest.json").write_text(json.dumps(manifest))
        shutil.rmtree(final, ignore_errors=True)
        tmp.rename(final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    size = sum(p.stat().st_size for p in final.iterdir())
    logger.info(
        f"screen cache: {frames} screens of {keys} in {time.perf_counter() - t0:.0f} s, "
        f"{size / 1e9:.2f} GB at {final}"
    )
    return final


def _build_key(
    root: Path, key: str, frames: int, shape: tuple, out: Path, palette: bool, progress: bool
) -> dict:
    """Decode `key`'s PNGs into `out/<key>.bin`: palette indices (raises `_TooManyColoursError` past 256
    colours) or RGB. Frames go by their `index` value, each exactly once."""
    h, w, _ = shape
    file = f"{key}.bin"
    codes = np.memmap(out / file, np.uint8, "w+", shape=(frames, h, w) if palette else (frames, h, w, 3))
    coder = _Palette() if palette else None
    seen = np.zeros(frames, bool)

    def decode(job: tuple[int, bytes]) -> None:
        i, png = job
        rgb = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR_RGB)
        if rgb is None or rgb.shape != (h, w, 3):
            raise UncacheableError(f"screen {i} of `{key}` decodes to {None if rgb is None else rgb.shape}")
        codes[i] = rgb if coder is None else coder.encode(rgb)

    pool = ThreadPoolExecutor(2)  # OpenCV's decoder releases the GIL
    try:
        with tqdm(total=frames, desc=f"screen cache {key}", unit="frame", disable=not progress) as bar:
            for path in sorted((root / "data").rglob("*.parquet")):
                table = pq.read_table(path, columns=[key, "index"])
                index = table.column("index").to_numpy()
                if index.min() < 0 or index.max() >= frames or seen[index].any():
                    raise UncacheableError(
                        f"{path.relative_to(root)} holds `index` values outside 0..{frames - 1} or twice"
                    )
                seen[index] = True
                pngs = table.column(key).combine_chunks().field("bytes").to_pylist()
                for _ in pool.map(decode, zip(index.tolist(), pngs, strict=True)):
                    bar.update()
    finally:
        pool.shutdown(cancel_futures=True)  # an interrupted build stops at once
    if not seen.all():
        raise UncacheableError(f"{int((~seen).sum())} of {frames} `index` values are missing")
    codes.flush()
    colours = None if coder is None else coder.colours.tolist()
    return {"file": file, "shape": list(codes.shape[1:]), "palette": colours}


class _Palette:
    """RGB -> palette index, the colours numbered as they first appear; thread-safe."""

    def __init__(self) -> None:
        self.lookup = np.full(1 << 24, -1, np.int16)  # packed 0xRRGGBB -> index
        self.colours = np.zeros((0, 3), np.uint8)
        self._lock = threading.Lock()

    def encode(self, rgb: np.ndarray) -> np.ndarray:
        packed = (rgb[..., 0].astype(np.int32) << 16) | (rgb[..., 1].astype(np.int32) << 8) | rgb[..., 2]
        index = self.lookup[packed]
        if (index < 0).any():
            with self._lock:
                new = np.unique(packed[self.lookup[packed] < 0])
                if len(self.colours) + len(new) > MAX_PALETTE:
                    raise _TooManyColoursError
                self.lookup[new] = np.arange(len(self.colours), len(self.colours) + len(new))
                added = np.stack([(new >> 16) & 255, (new >> 8) & 255, new & 255], axis=1)
                self.colours = np.concatenate([self.colours, added.astype(np.uint8)])
            index = self.lookup[packed]
        return index.astype(np.uint8)


@contextmanager
def _lock(root: Path) -> Iterator[None]:
    """An exclusive lock on the dataset root's folder (no lock file left behind)."""
    fd = os.open(root, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock
