"""Read AGC screens in worker processes: validate, bring to 210x160 RGB, histogram, hand back PNG bytes.

This module is what the decode pool imports (spawned workers), so it imports neither torch nor
lerobot. One task is a chunk of consecutive frames of one episode.

Screens that already are 8-bit RGB 210x160 PNGs (every v2 screen) are passed through as their
original file bytes: nothing is re-encoded, so the dataset holds exactly the source pixels, and
the decode here is only a check that the file is a complete, readable image of the right size.
Other screens (213-px v1 captures, grey, alpha, palette or 16-bit PNGs) are converted and
re-encoded losslessly.
"""

from __future__ import annotations

import signal
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from dataset_tools.agc_errors import AgcFormatError
from dataset_tools.agc_layout import SCREEN_HEIGHT, SCREEN_WIDTH

# v1 captures are 213 px high: gym's 210 px frame is rows 4..212 plus one black row (agc-format.md).
TALL_HEIGHT = 213
TALL_CROP_TOP = 4
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Re-encoding level for converted screens: PIL's level 6 is what lerobot uses for image datasets.
PNG_LEVEL = 6


@dataclass(frozen=True)
class ScreenChunk:
    """Consecutive kept frames of one episode.

    Attributes:
        episode: position of the episode in the conversion.
        start: index of the chunk's first frame within the episode.
        paths: source screen files.
        frames: their AGC frame numbers (for messages).
        dest: where to write each PNG (video staging) instead of returning bytes; None for bytes.
        recompress: re-encode every screen at this PNG level (smaller files) instead of passing
            source bytes through.
    """

    episode: int
    start: int
    paths: tuple[str, ...]
    frames: tuple[int, ...]
    dest: tuple[str, ...] | None = None
    recompress: int | None = None


@dataclass(frozen=True)
class ChunkResult:
    """What `process_chunk` hands back.

    Attributes:
        pngs: one PNG (bytes) per frame, or None when written to `dest`.
        hist: `(3, 256)` int64, per RGB channel, pixel counts of each value over the chunk.
        resized: screens brought from 213 to 210 px.
        reencoded: screens whose PNG had to be re-encoded (not passed through).
    """

    episode: int
    start: int
    pngs: list[bytes] | None
    hist: np.ndarray
    resized: int
    reencoded: int


def quiet_opencv() -> None:
    """Silence OpenCV's own warnings (e.g. "PNG input buffer is incomplete"): a bad screen is
    reported once, as an `AgcFormatError` naming the file."""
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)


def init_worker() -> None:
    """Pool initializer: one OpenCV thread per process (the pool provides the parallelism), quiet.

    Ctrl-C reaches the whole process group: workers ignore it, and the parent, which gets it too,
    stops the pool and removes the temporary output (no traceback per worker).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    cv2.setNumThreads(1)
    quiet_opencv()


def is_rgb8_png(data: bytes) -> bool:
    """True for an 8-bit truecolour (RGB, colour type 2) PNG: its bytes decode to RGB as they are."""
    # IHDR is always the first chunk: signature(8) length(4) type(4) width(4) height(4) depth(1) colour(1).
    return (
        len(data) > 26 and data[:8] == PNG_SIGNATURE and data[12:16] == b"IHDR" and data[24:26] == b"\x08\x02"
    )


def normalize_screen(img: np.ndarray, path: str | Path, frame: int) -> tuple[np.ndarray, bool]:
    """An OpenCV-decoded screen (`IMREAD_UNCHANGED`) as `(210, 160, 3)` uint8 in OpenCV's BGR order.

    The screen stays BGR: a passed-through PNG never needs an RGB array, and reversing the
    channels of every frame would cost as much as the decode's validation itself.

    Returns:
        (bgr, resized): resized is True for a 213-px v1 capture (cropped and padded).

    Raises:
        AgcFormatError: a size other than 210x160 or 213x160, or a pixel type other than 8/16 bit.
    """
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise AgcFormatError(f"screen of frame {frame} has unsupported pixel type {img.dtype}", path)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    h, w = img.shape[:2]
    if (h, w) == (SCREEN_HEIGHT, SCREEN_WIDTH):
        return img, False
    if (h, w) == (TALL_HEIGHT, SCREEN_WIDTH):
        out = np.zeros((SCREEN_HEIGHT, SCREEN_WIDTH, 3), dtype=np.uint8)
        out[: SCREEN_HEIGHT - 1] = img[TALL_CROP_TOP:]
        return out, True
    raise AgcFormatError(
        f"screen of frame {frame} is {h}x{w}, expected {SCREEN_HEIGHT}x{SCREEN_WIDTH} "
        f"(v2) or {TALL_HEIGHT}x{SCREEN_WIDTH} (v1)",
        path,
    )


def load_screen(path: str | Path, frame: int = -1) -> tuple[np.ndarray, bytes | None, bool]:
    """Read and check one screen.

    Returns:
        (bgr, original, resized): the `(210, 160, 3)` uint8 BGR screen; the file's bytes when they
        can be stored as they are (8-bit RGB 210x160 PNG), else None; whether it was resized.

    Raises:
        AgcFormatError: unreadable, not an image, or a wrong size; names the file and frame.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise AgcFormatError(f"cannot read screen of frame {frame}: {e.strerror}", path) from None
    img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if img is None:
        raise AgcFormatError(f"screen of frame {frame} is not a readable image (empty or corrupt)", path)
    bgr, resized = normalize_screen(img, path, frame)
    passthrough = not resized and is_rgb8_png(data)
    return bgr, (data if passthrough else None), resized


def read_screen(path: str | Path, frame: int = -1) -> np.ndarray:
    """One screen as the `(210, 160, 3)` uint8 RGB array the dataset stores (see `load_screen`)."""
    return np.ascontiguousarray(load_screen(path, frame)[0][..., ::-1])


def encode_png(bgr: np.ndarray, level: int = PNG_LEVEL) -> bytes:
    """Lossless PNG bytes of a BGR `(H, W, 3)` uint8 image (OpenCV order; the PNG holds RGB)."""
    ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, level])
    if not ok:  # pragma: no cover - OpenCV only fails here on out-of-memory
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def channel_histogram(bgr: np.ndarray) -> np.ndarray:
    """`(3, 256)` int64 value counts per channel, in RGB order, of a BGR `(H, W, 3)` uint8 image."""
    # cv2.calcHist is ~4x faster than np.bincount here; its float32 counts are exact below 2**24.
    return np.stack([cv2.calcHist([bgr], [c], None, [256], [0, 256])[:, 0] for c in (2, 1, 0)]).astype(
        np.int64
    )


def process_chunk(chunk: ScreenChunk) -> ChunkResult:
    """Read, check and histogram the screens of `chunk`; return or write their PNGs."""
    hist = np.zeros((3, 256), dtype=np.int64)
    pngs: list[bytes] = []
    resized = reencoded = 0
    for i, (path, frame) in enumerate(zip(chunk.paths, chunk.frames, strict=True)):
        bgr, original, was_resized = load_screen(path, frame)
        hist += channel_histogram(bgr)
        resized += was_resized
        if original is not None and chunk.recompress is None:
            png = original
        else:
            reencoded += 1
            # Video staging frames are read back once by the encoder: favour speed over size.
            level = chunk.recompress if chunk.recompress is not None else PNG_LEVEL
            png = encode_png(bgr, 1 if chunk.dest is not None else level)
        if chunk.dest is not None:
            Path(chunk.dest[i]).write_bytes(png)
        else:
            pngs.append(png)
    return ChunkResult(
        chunk.episode, chunk.start, None if chunk.dest is not None else pngs, hist, resized, reencoded
    )
