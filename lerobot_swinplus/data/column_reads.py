"""lerobot 0.6's delta-timestamp reads, one column at a time: a backport of huggingface/lerobot#4314.

`lerobot-train` loads `n_obs_steps` frames per sample through the dataset's delta indices, and
`DatasetReader._query_hf_dataset` reads each delta-indexed key as `hf_dataset[key][indices]`. With
`datasets` >= 4.4 a dataset with a custom transform (lerobot's `hf_transform_to_torch`) no longer
takes the column fast path there: the rows are formatted whole, every column's embedded image
decoded, and one column kept (huggingface/lerobot #2895, #4392). For the main job's two frames that
is most of a sample's cost: 4.2 ms against 1.0 ms without delta indices (docs/performance.md).

Upstream's fix (#4314, after 0.6.1) reads each key through a `select_columns` view, which formats
only that column. `install()` gives lerobot 0.6's `DatasetReader` the same method: the items are
the same tensors (`tests/test_column_reads.py` compares every key, padding included), and nothing in
site-packages changes. The plugin installs it when it is imported, which `lerobot-train` does
before it builds its dataset. A forked DataLoader worker inherits it; a spawned one, lerobot 0.6.1's
default (`--dataloader_multiprocessing_context=spawn`), imports no plugin and reads without it, so
every job here asks lerobot for fork (`jobs.commands.WORKER_CONTEXT`), and a `lerobot-train` of
one's own should too (or `--num_workers=0`). `SWINPLUS_COLUMN_READS=0` leaves lerobot's own method
in place (the old path, for `bench/bench_train_paths.py`).
"""

from __future__ import annotations

import os
from importlib.metadata import version
from typing import Any

import torch

ENV_SWITCH = "SWINPLUS_COLUMN_READS"


def query_hf_dataset(self: Any, query_indices: dict[str, list[int]]) -> dict[str, torch.Tensor]:
    """`DatasetReader._query_hf_dataset` reading each key through a one-column view of the dataset.

    The views are kept per reader and rebuilt when its `hf_dataset` is replaced (a reader reloads it
    after `finalize`). Video keys are skipped, as upstream does: their frames come from the decoder.
    """
    views = getattr(self, "_swinplus_views", None)
    if views is None or views[0] is not self.hf_dataset:
        views = (self.hf_dataset, {})
        self._swinplus_views = views
    result: dict[str, torch.Tensor] = {}
    for key, q_idx in query_indices.items():
        if key in self._meta.video_keys:
            continue
        relative = (
            q_idx
            if self._absolute_to_relative_idx is None
            else [self._absolute_to_relative_idx[idx] for idx in q_idx]
        )
        if key not in views[1]:
            views[1][key] = self.hf_dataset.select_columns([key])
        result[key] = torch.stack(views[1][key][relative][key])
    return result


def install() -> bool:
    """Give lerobot 0.6's `DatasetReader` the one-column reads; True if they are in place.

    Only for lerobot 0.6.x, whose reader this method was written against (a later lerobot has
    upstream's own fix), and not with `SWINPLUS_COLUMN_READS=0`.
    """
    if os.environ.get(ENV_SWITCH, "1") == "0" or not version("lerobot").startswith("0.6."):
        return False
    from lerobot.datasets.dataset_reader import DatasetReader

    if DatasetReader._query_hf_dataset is not query_hf_dataset:
        DatasetReader._upstream_query_hf_dataset = DatasetReader._query_hf_dataset
        DatasetReader._query_hf_dataset = query_hf_dataset
    return True


def uninstall() -> None:
    """Restore lerobot's own method (for the tests that compare the two)."""
    from lerobot.datasets.dataset_reader import DatasetReader

    upstream = getattr(DatasetReader, "_upstream_query_hf_dataset", None)
    if upstream is not None:
        DatasetReader._query_hf_dataset = upstream
