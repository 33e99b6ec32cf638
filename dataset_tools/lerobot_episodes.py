"""Write whole episodes into a LeRobot 0.6 dataset, faster than `add_frame` per frame.

`ImageEpisodeWriter` (image storage) writes each episode as one parquet row group whose image
column holds PNG bytes as they are (`struct<bytes, path>`, what `datasets.Image` stores), and
registers it through lerobot's public `LeRobotDatasetMetadata` API (`save_episode_tasks`,
`save_episode`, `finalize`), so `meta/` (info, tasks, episodes, stats) is lerobot's own code.
It skips what makes the plain loop slow on Atari screens (measured, docs/performance.md):
a PNG re-encode per frame in `add_frame`, a per-row `datasets.map` to embed the files, and
image statistics over sampled frames decoded again. Image statistics come instead from exact
per-channel histograms of every frame, computed by the decode workers.

`VideoEpisodeWriter` (video storage) hands staged PNGs to lerobot's own writer
(`LeRobotDataset.save_episode(episode_data=...)`), which encodes the video.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from lerobot.datasets.compute_stats import DEFAULT_QUANTILES, compute_episode_stats
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.datasets.feature_utils import get_hf_features_from_features
from lerobot.datasets.utils import DEFAULT_IMAGE_PATH, update_chunk_file_indices

from dataset_tools.agc_layout import SCREEN_HEIGHT, SCREEN_WIDTH
from dataset_tools.agc_values import VALUES_FEATURE

IMAGE_KEY = "observation.image"
# Per-row overhead of the non-image columns in parquet, for the file-size rotation estimate.
_ROW_BYTES = 64


def agc_features(
    action_names: Sequence[str], storage: str = "image", values: bool = False
) -> dict[str, dict]:
    """The dataset's features: image or video screen, discrete action named by the kept set, labels,
    and with `values` the expert's value of each class (`agc_values.VALUES_FEATURE`)."""
    features = {
        IMAGE_KEY: {
            "dtype": "video" if storage == "video" else "image",
            "shape": (SCREEN_HEIGHT, SCREEN_WIDTH, 3),
            "names": ["height", "width", "channel"],
        },
        "action": {"dtype": "int64", "shape": (1,), "names": list(action_names)},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "agc_frame": {"dtype": "int64", "shape": (1,), "names": None},
        "agc_action": {"dtype": "int64", "shape": (1,), "names": None},
    }
    if values:
        features[VALUES_FEATURE] = {
            "dtype": "float32",
            "shape": (len(action_names),),
            "names": list(action_names),
        }
    return features


def image_stats_from_histogram(hist: np.ndarray, n_images: int) -> dict[str, np.ndarray]:
    """lerobot-format image statistics from exact per-channel value counts.

    Args:
        hist: `(3, 256)` pixel counts per RGB channel and value, over `n_images` images.

    Returns:
        min, max, mean, std, q01 .. q99 of shape `(3, 1, 1)` in [0, 1] (lerobot divides uint8
        statistics by 255), and count `(1,)` = `n_images`, as `compute_episode_stats` gives.
    """
    hist = hist.astype(np.float64)
    values = np.arange(256, dtype=np.float64)
    total = hist.sum(axis=1)
    mean = hist @ values / total
    var = np.maximum(hist @ values**2 / total - mean**2, 0.0)
    nonzero = hist > 0
    vmin = np.argmax(nonzero, axis=1).astype(np.float64)
    vmax = 255 - np.argmax(nonzero[:, ::-1], axis=1).astype(np.float64)
    cdf = np.cumsum(hist, axis=1)
    stats = {"min": vmin, "max": vmax, "mean": mean, "std": np.sqrt(var)}
    for q in DEFAULT_QUANTILES:
        # The smallest value whose cumulative count reaches q of the pixels (exact, no binning).
        stats[f"q{int(q * 100):02d}"] = np.array(
            [np.searchsorted(cdf[c], q * total[c]) for c in range(3)], dtype=np.float64
        )
    out = {k: (v / 255.0).reshape(3, 1, 1) for k, v in stats.items()}
    out["count"] = np.array([n_images])
    return out


class ImageEpisodeWriter:
    """Episode-at-a-time writer of an image-storage LeRobot dataset at `root` (which must not exist)."""

    def __init__(
        self,
        root: Path,
        repo_id: str,
        fps: int,
        features: dict[str, dict],
        *,
        data_files_size_in_mb: int | None = None,
        chunks_size: int | None = None,
    ):
        self.meta = LeRobotDatasetMetadata.create(
            repo_id=repo_id,
            fps=fps,
            features=features,
            root=root,
            use_videos=False,
            data_files_size_in_mb=data_files_size_in_mb,
            chunks_size=chunks_size,
        )
        self.root = Path(root)
        self._schema = get_hf_features_from_features(self.meta.features).arrow_schema
        self._writer: pq.ParquetWriter | None = None
        self._chunk = self._file = 0
        self._file_bytes = 0
        self._frames = 0

    def add_episode(
        self, task: str, columns: dict[str, np.ndarray], pngs: Sequence[bytes], image_hist: np.ndarray
    ) -> None:
        """Append one episode.

        Args:
            task: the episode's task string.
            columns: the non-image features (action, next.reward, ...) as `(m,)` arrays.
            pngs: m PNG files (bytes) of `(210, 160, 3)` RGB screens.
            image_hist: `(3, 256)` per-channel pixel value counts over the m screens.
        """
        m = len(pngs)
        ep = self.meta.total_episodes
        self.meta.save_episode_tasks([task])
        cols = dict(columns)
        cols["timestamp"] = (np.arange(m) / self.meta.fps).astype(np.float32)
        cols["frame_index"] = np.arange(m, dtype=np.int64)
        cols["episode_index"] = np.full(m, ep, dtype=np.int64)
        cols["index"] = np.arange(self._frames, self._frames + m, dtype=np.int64)
        cols["task_index"] = np.full(m, self.meta.get_task_index(task), dtype=np.int64)
        stats = compute_episode_stats(cols, self.meta.features)
        stats[IMAGE_KEY] = image_stats_from_histogram(image_hist, m)

        # Start a new file when this one would pass the size limit, as lerobot's writer does.
        ep_bytes = sum(len(p) for p in pngs) + _ROW_BYTES * m
        limit = self.meta.data_files_size_in_mb * 1024**2
        if self._writer is not None and self._file_bytes + ep_bytes >= limit:
            self._writer.close()
            self._writer = None
            self._chunk, self._file = update_chunk_file_indices(
                self._chunk, self._file, self.meta.chunks_size
            )
            self._file_bytes = 0
        if self._writer is None:
            path = self.root / self.meta.data_path.format(chunk_index=self._chunk, file_index=self._file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = pq.ParquetWriter(
                path, schema=self._schema, compression="snappy", use_dictionary=True
            )

        arrays = []
        for field in self._schema:
            if field.name == IMAGE_KEY:
                names = pa.array([f"frame-{i:06d}.png" for i in range(m)], type=pa.string())
                arrays.append(
                    pa.StructArray.from_arrays(
                        [pa.array(pngs, type=pa.binary()), names], fields=list(field.type)
                    )
                )
            else:
                column = cols[field.name]
                # A vector feature `(m, n)`: pyarrow takes its rows as a list.
                arrays.append(pa.array(list(column) if column.ndim > 1 else column, type=field.type))
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self._schema))
        self._file_bytes += ep_bytes

        meta = {
            "data/chunk_index": self._chunk,
            "data/file_index": self._file,
            "dataset_from_index": self._frames,
            "dataset_to_index": self._frames + m,
        }
        self.meta.save_episode(ep, m, [task], stats, meta)
        self._frames += m

    def finalize(self) -> None:
        """Close the data file and flush lerobot's metadata; the dataset is then complete."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        self.meta.finalize()

    def close(self) -> None:
        """Release files after a failure, before the folder is discarded.

        lerobot's metadata flushes its buffer when garbage-collected (`__del__`): finalizing it
        now makes that happen inside the temporary folder, not after it was removed (which would
        recreate part of it).
        """
        with contextlib.suppress(Exception):
            if self._writer is not None:
                self._writer.close()
                self._writer = None
        with contextlib.suppress(Exception):
            self.meta.finalize()


class VideoEpisodeWriter:
    """Episode-at-a-time writer of a video-storage dataset through lerobot's own `LeRobotDataset`."""

    def __init__(self, root: Path, repo_id: str, fps: int, features: dict[str, dict]):
        # Imported here: it costs ~2 s more than the metadata module, and image storage never needs it.
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        # pyav, not torchcodec: without a system FFmpeg, torchcodec logs a traceback while failing.
        self.dataset = LeRobotDataset.create(
            repo_id, fps, features, root=root, use_videos=True, video_backend="pyav"
        )
        self.root = Path(root)

    def staging_paths(self, episode_index: int, m: int) -> list[Path]:
        """Where lerobot's encoder reads the m PNG frames of an episode (folder created)."""
        first = self.root / DEFAULT_IMAGE_PATH.format(
            image_key=IMAGE_KEY, episode_index=episode_index, frame_index=0
        )
        first.parent.mkdir(parents=True, exist_ok=True)
        return [
            self.root
            / DEFAULT_IMAGE_PATH.format(image_key=IMAGE_KEY, episode_index=episode_index, frame_index=i)
            for i in range(m)
        ]

    @property
    def total_episodes(self) -> int:
        return self.dataset.meta.total_episodes

    def add_episode(self, task: str, columns: dict[str, np.ndarray], frame_paths: Sequence[Path]) -> None:
        """Append one episode whose frames are staged at `staging_paths(...)`.

        lerobot encodes them into the episode's video and removes them.
        """
        m = len(frame_paths)
        buffer: dict = {"size": m, "task": [task] * m, IMAGE_KEY: [str(p) for p in frame_paths]}
        buffer.update({k: np.asarray(v) for k, v in columns.items()})
        buffer["timestamp"] = (np.arange(m) / self.dataset.fps).astype(np.float32)
        buffer["frame_index"] = np.arange(m, dtype=np.int64)
        buffer["episode_index"] = self.dataset.meta.total_episodes
        buffer["index"] = buffer["task_index"] = None  # filled in by save_episode
        self.dataset.save_episode(episode_data=buffer)

    def finalize(self) -> None:
        self.dataset.finalize()
        # lerobot removes each episode's staged frames but leaves the empty images/ folders.
        staged = self.root / "images"
        if staged.is_dir() and not any(p.is_file() for p in staged.rglob("*")):
            shutil.rmtree(staged)

    def close(self) -> None:
        """Release files after a failure, before the folder is discarded (see `ImageEpisodeWriter.close`)."""
        with contextlib.suppress(Exception):
            self.dataset.finalize()
