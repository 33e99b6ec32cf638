"""Tiny LeRobot datasets of real ALE Ms. Pac-Man frames, built by the tests themselves."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

from dataset_tools.agc_layout import PAPER_ACTIONS

ACTIONS = list(PAPER_ACTIONS)

FEATURES = {
    "observation.image": {"dtype": "image", "shape": (210, 160, 3), "names": ["height", "width", "channel"]},
    "action": {"dtype": "int64", "shape": (1,), "names": list(PAPER_ACTIONS)},
    "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
    "next.done": {"dtype": "bool", "shape": (1,), "names": None},
}


def play_frames(n_frames: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`n_frames` screens `(T, 210, 160, 3)` uint8 from ALE Ms. Pac-Man with random paper actions.

    Returns (screens, class indices `(T,)` int64, rewards `(T,)` float32). Actions are held for 8
    decisions so the frames look like play, not jitter.
    """
    import ale_py

    gym.register_envs(ale_py)
    env = gym.make("ALE/MsPacman-v5", repeat_action_probability=0.0, full_action_space=False)
    meanings = env.unwrapped.get_action_meanings()
    ale_ids = [meanings.index(name) for name in PAPER_ACTIONS]
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    screens, actions, rewards = [], [], []
    a = 0
    for t in range(n_frames):
        if t % 8 == 0:
            a = int(rng.integers(len(PAPER_ACTIONS)))
        screens.append(obs)
        actions.append(a)
        obs, r, term, trunc, _ = env.step(ale_ids[a])
        rewards.append(r)
        if term or trunc:
            obs, _ = env.reset()
    env.close()
    return np.stack(screens), np.asarray(actions, np.int64), np.asarray(rewards, np.float32)


def make_mspacman_dataset(
    root: Path,
    n_frames: int = 48,
    n_episodes: int = 3,
    repo_id: str = "local/mspacman",
    rewards: np.ndarray | None = None,
):
    """Write a LeRobot dataset of `n_frames` Ms. Pac-Man frames split into `n_episodes` episodes;
    `rewards` `(n_frames,)` replaces the game's (its first seconds score nothing)."""
    from lerobot.datasets import LeRobotDataset

    screens, actions, played = play_frames(n_frames)
    rewards = played if rewards is None else rewards
    ds = LeRobotDataset.create(repo_id, fps=15, features=FEATURES, root=root, use_videos=False)
    bounds = np.linspace(0, n_frames, n_episodes + 1).astype(int)
    for e in range(n_episodes):
        for t in range(bounds[e], bounds[e + 1]):
            ds.add_frame(
                {
                    "observation.image": screens[t],
                    "action": np.array([actions[t]], dtype=np.int64),
                    "next.reward": np.array([rewards[t]], dtype=np.float32),
                    "next.done": np.array([t == bounds[e + 1] - 1]),
                    "task": "mspacman",
                }
            )
        ds.save_episode()
    ds.finalize()
    return ds


def train_command(
    dataset: Path,
    out: Path,
    *flags: str,
    repo_id: str = "local/mspacman",
    steps: int = 2,
    save_freq: int | None = 2,
    log_freq: int | None = None,
) -> list[str]:
    """A few CPU `lerobot-train` steps of a swinplus policy at batch 4 on `dataset` into `out`, with
    `flags` (more `--policy.*` flags) after `--policy.type`."""
    cmd = ["lerobot-train", "--policy.type=swinplus", *flags, f"--dataset.repo_id={repo_id}"]
    cmd += [f"--dataset.root={dataset}", "--policy.device=cpu", f"--output_dir={out}"]
    cmd += [f"--steps={steps}", "--batch_size=4", "--num_workers=0"]
    cmd += [f"--log_freq={log_freq}"] if log_freq is not None else []
    return cmd + ([f"--save_freq={save_freq}"] if save_freq is not None else [])


def run_cli(args: list[str], cwd: Path, env: dict[str, str] | None = None, timeout: float = 600) -> str:
    """Run one of this environment's console scripts offline (plus `env`); fail with its output
    tail. Returns stdout + stderr.

    The script runs in a session of its own, and whatever is left of that session when it returns
    or times out is killed: `accelerate launch` starts its ranks as children, and a test that fails
    or times out must not leave a rank behind waiting for its peer.
    """
    proc = subprocess.Popen(
        [str(Path(sys.executable).parent / args[0]), *args[1:]],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        env={**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", **(env or {})},
        start_new_session=True,
    )
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
    assert proc.returncode == 0, stdout[-3000:] + stderr[-3000:]
    return stdout + stderr


# A small two-frame Swin+ (same blocks, shifts, masks and heads; fewer pixels and channels): model tests
# and compilation stay short.
SMALL = dict(input_size=(72, 78), patch_size=(8, 6), embed_dims=(8, 32), n_obs_steps=2, token_norm="none")


def make_config(backbone: str = "swinplus", **kwargs):
    """A `SwinPlusConfig` with the features a Ms. Pac-Man dataset gives (no dataset needed)."""
    from lerobot.configs import FeatureType, PolicyFeature

    from lerobot_swinplus import SwinPlusConfig

    return SwinPlusConfig(
        device="cpu",
        backbone=backbone,
        action_names=ACTIONS,
        input_features={"observation.image": PolicyFeature(FeatureType.VISUAL, (3, 210, 160))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (1,))},
        **kwargs,
    )


def make_checkpoint(path: Path, seed: int = 0, **config_kwargs) -> Path:
    """An untrained swinplus `pretrained_model/` folder (config, weights, processors with a background
    from real frames), as `lerobot-train` writes it, without training. Returns `path`."""
    import torch
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_swinplus import SwinPlusPolicy
    from lerobot_swinplus.policy.processor_swinplus import compute_background

    torch.manual_seed(seed)
    config = make_config(**config_kwargs)
    policy = SwinPlusPolicy(config)
    pre, post = make_pre_post_processors(config)
    screens, _, _ = play_frames(16, seed=seed)
    frames = torch.from_numpy(screens).permute(0, 3, 1, 2).float() / 255.0
    step = pre.steps[-1]
    step.background, step.mean, step.std = compute_background(frames)
    for thing in (policy, pre, post):
        thing.save_pretrained(path)
    return Path(path)
