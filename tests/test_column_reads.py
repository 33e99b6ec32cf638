"""The one-column delta-timestamp reads (`column_reads`) give lerobot's own items, key by key."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.datasets.dataset_reader import DatasetReader

from lerobot_swinplus import column_reads


def _items(root: Path, delta: dict[str, list[float]], indices: list[int]) -> list[dict]:
    dataset = LeRobotDataset("local/mspacman", root=root, delta_timestamps=delta)
    return [dataset[i] for i in indices]


@pytest.mark.parametrize("episodes", [None, [1, 2]])
def test_column_reads_give_lerobots_items(mspacman_dataset: Path, episodes: list[int] | None) -> None:
    """Two stacked frames and a dt-style context (actions, a reward window past the episode's end),
    over every frame, on the whole dataset and on an episode subset (relative indices)."""
    fps = LeRobotDataset("local/mspacman", root=mspacman_dataset).fps
    delta = {
        "observation.image": [-1 / fps, 0.0],
        "action": [k / fps for k in range(-3, 1)],
        "next.reward": [k / fps for k in range(-3, 9)],
    }
    assert column_reads.install(), "the plugin installs the column reads on lerobot 0.6"
    assert DatasetReader._query_hf_dataset is column_reads.query_hf_dataset
    kwargs = {} if episodes is None else {"episodes": episodes}
    dataset = LeRobotDataset("local/mspacman", root=mspacman_dataset, delta_timestamps=delta, **kwargs)
    indices = list(range(len(dataset)))
    new = [dataset[i] for i in indices]
    column_reads.uninstall()
    try:
        dataset = LeRobotDataset("local/mspacman", root=mspacman_dataset, delta_timestamps=delta, **kwargs)
        old = [dataset[i] for i in indices]
    finally:
        column_reads.install()
    assert any(item["next.reward_is_pad"].any() for item in old), "the windows reach past episode ends"
    for a, b in zip(new, old, strict=True):
        assert a.keys() == b.keys()
        for key, value in b.items():
            if isinstance(value, torch.Tensor):
                assert a[key].dtype == value.dtype and torch.equal(a[key], value), key
            else:
                assert a[key] == value, key


def test_switch_leaves_lerobots_reader(monkeypatch: pytest.MonkeyPatch) -> None:
    column_reads.uninstall()
    try:
        monkeypatch.setenv(column_reads.ENV_SWITCH, "0")
        assert not column_reads.install()
        assert DatasetReader._query_hf_dataset is not column_reads.query_hf_dataset
    finally:
        monkeypatch.delenv(column_reads.ENV_SWITCH)
        column_reads.install()
