"""The screen cache (`data.screen_cache`, `data.cached_items`): lerobot's own items, key by key, built
once, rebuilt when the dataset changes, never half-written, and off unless asked for."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets import LeRobotDataset

from lerobot_swinplus.data import cached_items, screen_cache

DELTA = {
    "observation.image": [-1 / 15, 0.0],
    "action": [k / 15 for k in range(-3, 1)],
    "next.reward": [k / 15 for k in range(-3, 9)],
}


@pytest.fixture
def dataset(mspacman_dataset: Path, tmp_path: Path) -> Path:
    """A copy of the 48-frame dataset: the cache is written beside it, and some tests change it."""
    root = tmp_path / "mspacman"
    shutil.copytree(mspacman_dataset, root)
    return root


@pytest.fixture
def cache_on(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(cached_items.ENV_SWITCH, "1")


def _assert_same(new: list[dict], old: list[dict]) -> None:
    assert len(new) == len(old)
    for a, b in zip(new, old, strict=True):
        assert list(a) == list(b), "the same keys in the same order"
        for key, value in b.items():
            if isinstance(value, torch.Tensor):
                assert a[key].dtype == value.dtype and torch.equal(a[key], value), key
            else:
                assert a[key] == value, key


def _items(root: Path, delta: dict | None = DELTA, **kwargs: object) -> list[dict]:
    ds = LeRobotDataset("local/mspacman", root=root, delta_timestamps=delta, **kwargs)
    return [ds[i] for i in range(len(ds))]


@pytest.mark.parametrize("delta", [DELTA, None], ids=["windows", "current frame"])
@pytest.mark.parametrize("episodes", [None, [1, 2]], ids=["all", "episodes 1-2"])
def test_cached_items_are_lerobots(
    dataset: Path, delta: dict | None, episodes: list[int] | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every item of the whole dataset and of an episode subset (relative indices): two stacked
    frames padded at episode starts, an action window, a reward window past the episode's end; or
    the current frame alone."""
    kwargs = {} if episodes is None else {"episodes": episodes}
    old = _items(dataset, delta, **kwargs)
    monkeypatch.setenv(cached_items.ENV_SWITCH, "1")
    reader = LeRobotDataset("local/mspacman", root=dataset, **kwargs)._ensure_reader()
    assert reader._swinplus_screens is not None, "the cache is built when the dataset is loaded"
    if delta:
        assert any(item["observation.image_is_pad"].any() for item in old)
        assert any(item["next.reward_is_pad"][-1] for item in old)
    _assert_same(_items(dataset, delta, **kwargs), old)


def test_palette_overflow_keeps_rgb(dataset: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """More colours than the palette holds: the screens are kept as RGB, and the items are the same."""
    old = _items(dataset)
    monkeypatch.setenv(cached_items.ENV_SWITCH, "1")
    monkeypatch.setattr(screen_cache, "MAX_PALETTE", 3)
    new = _items(dataset)
    screens = screen_cache.open_cache(dataset, ["observation.image"])["observation.image"]
    assert screens.palette is None and screens.codes.shape == (48, 210, 160, 3)
    _assert_same(new, old)


def test_built_once_and_rebuilt_when_stale(dataset: Path, cache_on: None) -> None:
    keys = ["observation.image"]
    assert screen_cache.open_cache(dataset, keys) is None
    first = screen_cache.ensure(dataset, keys)["observation.image"]
    manifest = screen_cache.cache_dir(dataset) / "manifest.json"
    built = manifest.stat().st_mtime_ns
    assert screen_cache.ensure(dataset, keys) is not None and manifest.stat().st_mtime_ns == built
    assert first.palette is not None and len(first.palette) <= 256 and first.codes.dtype == np.uint8
    data_file = next((dataset / "data").rglob("*.parquet"))
    os.utime(data_file, ns=(built, built + 10**9))  # the dataset rewritten in place
    assert screen_cache.open_cache(dataset, keys) is None, "a stale cache is not read"
    assert screen_cache.ensure(dataset, keys) is not None
    assert manifest.stat().st_mtime_ns != built, "rebuilt"


def test_failed_build_leaves_nothing(dataset: Path, cache_on: None, monkeypatch: pytest.MonkeyPatch) -> None:
    """A build that stops half-way (here the 10th screen fails) leaves no cache and no partial folder,
    and the dataset reads its PNGs."""
    calls = {"n": 0}
    decode = screen_cache.cv2.imdecode

    def failing(*args: object) -> np.ndarray:
        calls["n"] += 1
        if calls["n"] == 10:
            raise KeyboardInterrupt
        return decode(*args)

    monkeypatch.setattr(screen_cache.cv2, "imdecode", failing)
    with pytest.raises(KeyboardInterrupt):
        LeRobotDataset("local/mspacman", root=dataset)
    assert not [p for p in dataset.parent.iterdir() if p.name.startswith("mspacman.screens")]


def test_unreadable_screens_fall_back_to_pngs(
    dataset: Path, cache_on: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(screen_cache.cv2, "imdecode", lambda *args: None)
    reader = LeRobotDataset("local/mspacman", root=dataset)._ensure_reader()
    assert reader._swinplus_screens is None
    assert not screen_cache.cache_dir(dataset).exists()


def test_off_by_default(dataset: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(cached_items.ENV_SWITCH, raising=False)
    assert LeRobotDataset("local/mspacman", root=dataset)._ensure_reader()._swinplus_screens is None
    assert not screen_cache.cache_dir(dataset).exists()


def test_forked_loader_workers_read_the_cache(dataset: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """lerobot-train's forked workers inherit the memory map: the same batches as without it."""

    def batches() -> list[dict]:
        ds = LeRobotDataset("local/mspacman", root=dataset, delta_timestamps=DELTA)
        loader = torch.utils.data.DataLoader(ds, batch_size=8, num_workers=1, multiprocessing_context="fork")
        return list(loader)

    old = batches()
    monkeypatch.setenv(cached_items.ENV_SWITCH, "1")
    new = batches()
    assert screen_cache.open_cache(dataset, ["observation.image"]) is not None
    for a, b in zip(new, old, strict=True):
        assert all(torch.equal(a[k], b[k]) for k in b if isinstance(b[k], torch.Tensor))


def test_uint8_items_convert_to_lerobots(dataset: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Opened with `return_uint8` (as lerobot-train's `make_dataset` opens it), the cached screens are
    uint8, and lerobot-train's conversion of a uint8 camera frame (float32, / 255) gives lerobot's own
    float item exactly."""
    old = _items(dataset)
    monkeypatch.setenv(cached_items.ENV_SWITCH, "1")
    new = _items(dataset, return_uint8=True)
    for a in new:
        assert a["observation.image"].dtype == torch.uint8
        a["observation.image"] = a["observation.image"].to(dtype=torch.float32) / 255.0
    _assert_same(new, old)


def test_a_read_only_parent_falls_back_to_pngs(
    dataset: Path, cache_on: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where the cache cannot be written beside the dataset, lerobot loads it and reads its PNGs."""
    mkdir = Path.mkdir

    def refused(self: Path, *args: object, **kwargs: object) -> None:
        if self.name.endswith(".partial"):  # the cache's folder; lerobot's own folders still work
            raise PermissionError(f"[Errno 13] Permission denied: '{self}'")
        mkdir(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", refused)
    new = _items(dataset)
    assert not screen_cache.cache_dir(dataset).exists()
    monkeypatch.delenv(cached_items.ENV_SWITCH)
    _assert_same(new, _items(dataset))
