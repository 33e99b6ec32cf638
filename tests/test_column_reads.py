"""The one-column delta-timestamp reads (`column_reads`) give lerobot's own items, key by key."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.datasets.dataset_reader import DatasetReader

from lerobot_swinplus.data import column_reads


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


def _worker_has_the_reads(_: int) -> None:
    assert DatasetReader._query_hf_dataset is column_reads.query_hf_dataset, "the worker reads without them"


def test_forked_loader_workers_read_one_column(mspacman_dataset: Path) -> None:
    """lerobot-train's workers get the reads only when forked (a spawned one imports no plugin), so the
    jobs' train command asks lerobot for fork."""
    from lerobot_swinplus.jobs.commands import WORKER_CONTEXT, train_command

    assert set(WORKER_CONTEXT) <= set(train_command(mspacman_dataset, Path("out"), 1, 4, 1, 1))
    assert column_reads.install()
    delta = {"observation.image": [-1 / 15, 0.0], "next.reward": [k / 15 for k in range(-3, 9)]}
    dataset = LeRobotDataset("local/mspacman", root=mspacman_dataset, delta_timestamps=delta)
    loader = torch.utils.data.DataLoader(
        dataset,
        batch_size=4,
        num_workers=1,
        multiprocessing_context="fork",
        worker_init_fn=_worker_has_the_reads,
    )
    batch = next(iter(loader))
    assert torch.equal(batch["next.reward"][0], dataset[0]["next.reward"])


@pytest.mark.slow
def test_lerobot_train_with_forked_workers_trains_as_with_spawned_ones(
    mspacman_dataset: Path, tmp_path: Path
) -> None:
    """The same dt run (the longest delta windows) with lerobot's default spawned workers and with the
    jobs' forked ones: the same batches, so the same weights after a few steps, tensor for tensor."""
    from lerobot_fixtures import run_cli
    from safetensors.torch import load_file

    from lerobot_swinplus.jobs.commands import train_command

    weights = {}
    for context in ("fork", "spawn"):
        out = tmp_path / context
        flags = ("--policy.backbone=dt", "--policy.dt_action_dropout=1.0", "--policy.dropout=0.0")
        argv = train_command(mspacman_dataset, out, 3, 4, 1, 1, flags)
        run_cli(["lerobot-train", *argv[1:], f"--dataloader_multiprocessing_context={context}"], tmp_path)
        weights[context] = load_file(out / "checkpoints" / "last" / "pretrained_model" / "model.safetensors")
    assert weights["fork"].keys() == weights["spawn"].keys()
    for name, tensor in weights["spawn"].items():
        assert torch.equal(weights["fork"][name], tensor), name
