"""Shared fixtures. Everything runs offline on the CPU."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("WANDB_MODE", "disabled")
sys.path.insert(0, str(Path(__file__).parent))

from lerobot_fixtures import make_mspacman_dataset  # noqa: E402


@pytest.fixture(autouse=True, scope="session")
def _own_baseline_cache(tmp_path_factory: pytest.TempPathFactory):
    """Baseline games the tests play (the jobs they run included) are cached apart, not in the user's
    cache (`lerobot_swinplus.game.baseline_cache`); the shipped table is read as usual."""
    before = os.environ.get("SWINPLUS_BASELINE_CACHE")
    os.environ["SWINPLUS_BASELINE_CACHE"] = str(tmp_path_factory.mktemp("baseline_cache"))
    yield
    if before is None:
        os.environ.pop("SWINPLUS_BASELINE_CACHE")
    else:
        os.environ["SWINPLUS_BASELINE_CACHE"] = before


@pytest.fixture(scope="session")
def mspacman_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 48-frame, 3-episode LeRobot dataset of ALE Ms. Pac-Man frames with int64 actions."""
    root = tmp_path_factory.mktemp("lerobot") / "mspacman"
    make_mspacman_dataset(root, n_frames=48, n_episodes=3)
    return root
