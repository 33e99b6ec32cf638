"""The generic policy contracts of lerobot's own `tests/policies/test_policies.py`, kept for swinplus:
the factory's classes, inputs left unchanged, an action that steps the env, clear errors on raw input."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.envs.factory import make_env
from lerobot.envs.utils import preprocess_observation
from lerobot.policies.factory import get_policy_class, make_policy_config, make_pre_post_processors
from lerobot_fixtures import make_checkpoint, make_config

from lerobot_swinplus import SwinPlusPolicy
from lerobot_swinplus.game import AtariEnvConfig


def test_get_policy_and_config_classes() -> None:
    """lerobot's check, verbatim: the class the factory returns names `config`'s class in its signature
    (a string annotation under `from __future__ import annotations` fails `issubclass`)."""
    policy_cls = get_policy_class("swinplus")
    policy_cfg = make_policy_config("swinplus")
    assert policy_cls.name == "swinplus"
    assert issubclass(
        policy_cfg.__class__, inspect.signature(policy_cls.__init__).parameters["config"].annotation
    )


@pytest.mark.parametrize("backbone", ["swinplus", "swin", "vit", "dt"])
def test_forward_and_select_action_leave_inputs_unchanged(backbone: str) -> None:
    torch.manual_seed(0)
    policy = SwinPlusPolicy(make_config(backbone, depths=(1, 1))).eval()
    batch = {"observation.image": torch.rand(2, 3, 252, 234), "action": torch.tensor([[1], [3]])}
    if backbone == "dt":
        k = policy.config.dt_context
        batch = {
            "observation.image": torch.rand(2, k, 3, 252, 234),
            "action": torch.randint(0, 4, (2, k, 1)),
            "next.reward": torch.rand(2, k + policy.config.dt_return_horizon - 1, 1),
        }
    before = {key: v.clone() for key, v in batch.items()}
    policy.forward(batch)
    frame = {"observation.image": torch.rand(2, 3, 252, 234)}
    frame_before = frame["observation.image"].clone()
    policy.reset()
    policy.select_action(frame)
    for key, v in batch.items():
        assert torch.equal(v, before[key]), key
    assert torch.equal(frame["observation.image"], frame_before)


@pytest.mark.parametrize(("backbone", "n_obs_steps"), [("swinplus", 1), ("swinplus", 2), ("dt", 1)])
def test_raw_env_observation_is_refused_with_how_to_build_the_input(backbone: str, n_obs_steps: int) -> None:
    """An env observation without the preprocessor (lerobot's (B, 3, 210, 160) frame) fails with the
    input swinplus expects and how to build it, not a reshape error inside the patch encoder."""
    policy = SwinPlusPolicy(make_config(backbone, n_obs_steps=n_obs_steps)).eval()
    raw = preprocess_observation({"pixels": np.zeros((1, 210, 160, 3), np.uint8)})
    with pytest.raises(ValueError, match=r"\(B, 3, 252, 234\).*make_pre_post_processors"):
        policy.select_action(raw)


def test_action_from_the_checkpoint_steps_the_env(tmp_path: Path) -> None:
    """lerobot-eval's path, two vector envs: env observation -> preprocessor -> select_action ->
    postprocessor -> env.step, for a few steps."""
    ckpt = make_checkpoint(tmp_path / "ckpt", n_obs_steps=2)
    policy = SwinPlusPolicy.from_pretrained(ckpt).eval()
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    cfg = AtariEnvConfig(max_episode_steps=4)
    env = make_env(cfg, n_envs=2)[cfg.type][0]
    try:
        obs, _ = env.reset(seed=[0, 1])
        policy.reset()
        for _ in range(4):
            with torch.inference_mode():
                action = post(policy.select_action(pre(preprocess_observation(obs))))
            assert action.shape == (2, 1) and action.dtype == torch.int64
            obs, reward, terminated, truncated, _ = env.step(action.numpy())
            assert reward.shape == (2,)
        assert truncated.all()
    finally:
        env.close()
