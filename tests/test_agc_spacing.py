"""The real-AGC path of the jobs trains on the env's decision spacing.

An AGC release holds every 60 Hz emulator frame; lerobot-eval's `atari` env decides every
`frameskip` (4) emulator frames. With `n_obs_steps=2`, lerobot-train pairs each frame with the
dataset's previous one, so the conversion must keep one frame per decision, or training would pair
frames 1/60 s apart that play never shows together.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from agc_fixtures import make_agc_root, source_of
from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.datasets.factory import resolve_delta_timestamps

from lerobot_swinplus import SwinPlusConfig
from lerobot_swinplus.game import AtariEnvConfig
from lerobot_swinplus.jobs.commands import REPO_ID
from lerobot_swinplus.jobs.pipeline.record_stages import convert_stage
from lerobot_swinplus.jobs.recipes import SCALES
from lerobot_swinplus.jobs.run_folder import Job


@pytest.mark.slow
def test_an_agc_release_converts_to_the_envs_decision_spacing(tmp_path: Path) -> None:
    root = make_agc_root(tmp_path, n_traj=2, n_frames=64)
    args = argparse.Namespace(agc_root=root, game="mspacman")
    job = Job(tmp_path / "run", SCALES["default"], args)
    job.logs.mkdir(parents=True)
    convert_stage(job, job.demos, job.dataset(0), "round0")  # the stage swinplus-pipeline --agc-root runs

    env = AtariEnvConfig()
    meta = LeRobotDatasetMetadata(REPO_ID, root=job.dataset(0))
    assert meta.fps == env.fps == 60 // env.frameskip  # one dataset frame per env decision

    # The pair lerobot-train builds for the recipe's policy (n_obs_steps=2), as its factory does.
    delta = resolve_delta_timestamps(SwinPlusConfig(n_obs_steps=2), meta)
    assert delta["observation.image"] == [-1 / meta.fps, 0.0]
    dataset = LeRobotDataset(REPO_ID, root=job.dataset(0), delta_timestamps=delta)
    source = source_of(root)
    spacings = []
    for i in range(len(dataset)):
        item = dataset[i]
        if bool(item["observation.image_is_pad"].reshape(-1)[0]):
            continue  # the first frame of an episode has no previous one
        episode = int(item["episode_index"])
        prev_frame = int(np.ravel(dataset.hf_dataset[i - 1]["agc_frame"])[0])
        frame = int(item["agc_frame"].reshape(-1)[0])
        shots = source[sorted(source)[episode]].frames
        pair = (item["observation.image"] * 255).round().byte().permute(0, 2, 3, 1).numpy()
        np.testing.assert_array_equal(pair[0], shots[prev_frame])
        np.testing.assert_array_equal(pair[1], shots[frame])
        spacings.append(frame - prev_frame)
    # Every pair is one decision apart in the emulator, except where the converter dropped a row
    # (an action outside the policy's set), which widens that one pair by whole decisions.
    assert spacings and min(spacings) == env.frameskip and all(s % env.frameskip == 0 for s in spacings)
    assert np.median(spacings) == env.frameskip
