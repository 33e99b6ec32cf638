"""lerobot 0.6's `DatasetReader.get_item` serving image keys from the screen cache (`screen_cache`).

With `SWINPLUS_SCREEN_CACHE=1` in the environment, a dataset whose images are stored as images (not
video, no depth maps) gets its screen cache when lerobot loads it: found, or built first (once per
dataset, `screen_cache.ensure`). Its items then take the screens, the current one and every
delta-indexed one, from the cache, and the other columns (plain scalars) and the episodes' bounds
from a copy in memory: the same tensors as lerobot's own items (`tests/test_screen_cache.py`
compares every item and key), at a tenth of the cost. Where the dataset was opened with
`return_uint8` (lerobot-train's `make_dataset` opens it so, for the video frames that its training
loop turns into float32 in [0, 1]), the cached screens come as uint8 too: a quarter of the bytes
through the loader's shared memory, and the same float32 after the loop's conversion.

lerobot-train loads its dataset in the main process, before it forks the loader workers, which
inherit the memory map. Without the variable, or where the cache cannot be built, the reader is
lerobot's (with `column_reads`).
"""

from __future__ import annotations

import functools
import os
from importlib.metadata import version
from typing import Any

import datasets
import numpy as np
import torch

from . import screen_cache

ENV_SWITCH = "SWINPLUS_SCREEN_CACHE"


def cached_keys(reader: Any) -> list[str]:
    """The image keys the cache can serve for `reader`'s dataset; none for video or depth datasets."""
    meta = reader._meta
    if meta.video_keys or meta.depth_keys:
        return []
    return list(meta.image_keys)


def attach(reader: Any) -> None:
    """Give a loaded reader its screen cache (`reader._swinplus_screens`), or None.

    With a cache, torch's loader workers hand their batches over by shared-memory file names
    (`file_system`) instead of file descriptors: lerobot-train's main process then took a batch's 12
    tensors in 2 ms instead of 6-11 ms, in which it fetched each descriptor from the worker over a
    socket. This is set here, before lerobot-train forks its workers, and only where the cache is on.
    """
    keys = cached_keys(reader) if os.environ.get(ENV_SWITCH, "0") == "1" else []
    reader._swinplus_screens = screen_cache.ensure(reader.root, keys) if keys else None
    if reader._swinplus_screens is not None:
        torch.multiprocessing.set_sharing_strategy("file_system")


def get_item(self: Any, idx: int) -> dict:
    """lerobot 0.6.1's `DatasetReader.get_item` for a dataset of image keys: the screens from the
    cache, the other columns from `_Rows`."""
    screens = getattr(self, "_swinplus_screens", None)
    rows = _rows_of(self) if screens is not None else None
    if rows is None:
        return self._upstream_get_item(idx)
    abs_idx = int(rows.columns["index"][idx])
    ep_idx = int(rows.columns["episode_index"][idx])
    query, padding = rows.query(self, abs_idx, ep_idx)
    item: dict[str, Any] = {}
    for column in self.hf_dataset.column_names:  # in the dataset's order, as lerobot's row read
        if column in screens:
            frames = screens[column].frames(query.get(column, [abs_idx]), self._return_uint8)
            item[column] = torch.from_numpy(frames if column in query else frames[0])
        else:
            item[column] = rows.columns[column][idx].clone()
    item.update(padding)
    for key, indices in query.items():
        if key not in screens:
            relative = (
                indices
                if self._absolute_to_relative_idx is None
                else [self._absolute_to_relative_idx[i] for i in indices]
            )
            item[key] = rows.columns[key][relative]
    if self._image_transforms is not None:
        for cam in self._meta.camera_keys:
            item[cam] = self._image_transforms(item[cam])
    item["task"] = self._meta.tasks.iloc[item["task_index"].item()].name
    return item


# `torch.tensor(x)` of a Python scalar, which is how lerobot's `hf_transform_to_torch` makes a column's
# value: every integer type to int64, every float type to torch's default float dtype.
_AS_TORCH = {"bool": torch.bool, **{t: torch.int64 for t in ("int8", "int16", "int32", "int64", "uint8")}}
_FLOATS = ("float16", "float32", "float64")


class _Rows:
    """A dataset's non-image columns in memory as tensors (72,082 rows x 10 columns: 6 MB), and its
    episodes' bounds: what lerobot reads per item through the `datasets` formatter and the episodes
    table. Only for columns of plain scalars (`datasets.Value`) and of fixed-length vectors of them
    (`datasets.List` with a `length`, such as the expert's press values)."""

    def __init__(self, reader: Any, columns: list[str]) -> None:
        arrays = reader.hf_dataset.with_format("numpy", columns=columns)[:]
        features = reader.hf_dataset.features
        self.columns = {
            c: torch.from_numpy(np.asarray(arrays[c])).to(_torch_dtype(_scalar(features[c]).dtype))
            for c in columns
        }
        episodes = reader._meta.episodes
        self.bounds = dict(
            zip(
                episodes["episode_index"],
                zip(episodes["dataset_from_index"], episodes["dataset_to_index"], strict=True),
                strict=True,
            )
        )

    def query(self, reader: Any, abs_idx: int, ep_idx: int) -> tuple[dict[str, list[int]], dict[str, Any]]:
        """`DatasetReader._get_query_indices`, from the bounds in memory."""
        if reader.delta_indices is None:
            return {}, {}
        start, end = self.bounds[ep_idx]
        query = {
            key: [max(start, min(end - 1, abs_idx + d)) for d in deltas]
            for key, deltas in reader.delta_indices.items()
        }
        padding = {
            f"{key}_is_pad": torch.BoolTensor([(abs_idx + d < start) | (abs_idx + d >= end) for d in deltas])
            for key, deltas in reader.delta_indices.items()
        }
        return query, padding


def _scalar(feature: Any) -> Any:
    """The `datasets.Value` of a column: itself, or the element of a fixed-length vector."""
    return feature.feature if isinstance(feature, datasets.List) else feature


def _plain(feature: Any) -> bool:
    """A column `_Rows` serves: a scalar of a numeric or bool type, or a fixed-length vector of one."""
    if isinstance(feature, datasets.List) and (feature.length is None or feature.length < 0):
        return False
    scalar = _scalar(feature)
    return isinstance(scalar, datasets.Value) and scalar.dtype in (*_AS_TORCH, *_FLOATS)


def _torch_dtype(name: str) -> torch.dtype:
    return torch.get_default_dtype() if name in _FLOATS else _AS_TORCH[name]


def _rows_of(reader: Any) -> _Rows | None:
    """The reader's `_Rows`, made at the first item and again when its `hf_dataset` is replaced; None
    where a non-image column is not a plain scalar (the item is then lerobot's)."""
    cached = getattr(reader, "_swinplus_rows", None)
    if cached is not None and cached[0] is reader.hf_dataset:
        return cached[1]
    features = reader.hf_dataset.features
    columns = [c for c in reader.hf_dataset.column_names if c not in reader._swinplus_screens]
    plain = all(_plain(features[c]) for c in columns)
    rows = (
        _Rows(reader, columns) if plain and {"index", "episode_index", "task_index"} <= set(columns) else None
    )
    reader._swinplus_rows = (reader.hf_dataset, rows)
    return rows


def _attaching(load: Any) -> Any:
    @functools.wraps(load)
    def wrapper(self: Any, *args: Any, **kwargs: Any) -> Any:
        out = load(self, *args, **kwargs)
        if self.hf_dataset is not None:
            attach(self)
        return out

    wrapper._swinplus = True
    return wrapper


def install() -> bool:
    """Give lerobot 0.6's `DatasetReader` the cached reads (they act only where `attach` finds or builds
    a cache); True if they are in place. Only for lerobot 0.6.x, whose `get_item` this copies."""
    if not version("lerobot").startswith("0.6."):
        return False
    from lerobot.datasets.dataset_reader import DatasetReader

    if DatasetReader.get_item is not get_item:
        DatasetReader._upstream_get_item = DatasetReader.get_item
        DatasetReader.get_item = get_item
        for name in ("try_load", "load_and_activate"):
            setattr(DatasetReader, name, _attaching(getattr(DatasetReader, name)))
    return True
