"""The training options beyond the paper that a lerobot user expects: a hidden Patch Encoder layer
(adopted by the default job), random-shift augmentation and a weight average (off by default)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch
from lerobot.datasets import LeRobotDatasetMetadata
from lerobot_fixtures import SMALL, make_config, run_cli, train_command
from safetensors.torch import load_file

from lerobot_swinplus import SwinPlusPolicy
from lerobot_swinplus.policy.processor_swinplus import compute_background, sample_dataset_frames
from lerobot_swinplus.policy.training_options import EMA_FILE, WeightAverage, random_shift


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"augment_shift": -1}, "augment_shift"),
        ({"augment_shift": 117}, "augment_shift"),
        ({"augment_shift": 2, "backbone": "dt"}, "augment_shift"),
        ({"ema_decay": 1.0}, "ema_decay"),
        ({"patch_hidden": -8}, "patch_hidden"),
        ({"patch_hidden": 64, "backbone": "vit"}, "patch_hidden"),
    ],
)
def test_invalid_values_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        make_config(**kwargs)


def test_patch_encoder_hidden_layer_round_trips(tmp_path: Path) -> None:
    """The default encoder is the paper's single convolution, with no parameter of the hidden layer;
    with it, the layers have the asked widths and are saved and reloaded exactly (that the frames still
    go in unstacked: tests/test_fast_paths.py)."""
    torch.manual_seed(0)
    plain = SwinPlusPolicy(make_config(**SMALL)).model.backbone.patch_encoder
    assert plain.out is None and plain.proj.out_channels == 8
    policy = SwinPlusPolicy(make_config(**SMALL, patch_hidden=16)).eval()
    encoder = policy.model.backbone.patch_encoder
    assert encoder.proj.out_channels == 16 and encoder.out.out_channels == 8
    policy.save_pretrained(tmp_path)
    reloaded = SwinPlusPolicy.from_pretrained(tmp_path)
    assert reloaded.config.patch_hidden == 16
    state = reloaded.state_dict()
    assert state.keys() == policy.state_dict().keys()
    for name, p in policy.state_dict().items():
        assert torch.equal(p, state[name]), name


def test_random_shift_translates_each_sample_and_its_stacked_frames_together() -> None:
    torch.manual_seed(0)
    x = torch.rand(8, 6, 30, 20)  # two stacked 3-channel frames per sample
    pad = 3
    out = random_shift(x, pad, torch.Generator().manual_seed(1))
    assert out.shape == x.shape and torch.equal(random_shift(x, 0), x)
    padded = torch.nn.functional.pad(x, (pad,) * 4, mode="replicate")
    offsets = []
    for b in range(len(x)):
        # Exactly one offset in [-pad, pad]^2 reproduces the sample, all six channels at once.
        found = [
            (oy, ox)
            for oy in range(2 * pad + 1)
            for ox in range(2 * pad + 1)
            if torch.equal(out[b], padded[b, :, oy : oy + 30, ox : ox + 20])
        ]
        assert len(found) == 1, b
        offsets.append(found[0])
    assert len(set(offsets)) > 1  # the samples move independently


def test_augmentation_only_in_training() -> None:
    torch.manual_seed(0)
    policy = SwinPlusPolicy(make_config(n_obs_steps=2, augment_shift=4))
    batch = {"observation.image": torch.rand(4, 2, 3, 252, 234)}
    flat = batch["observation.image"].flatten(1, 2)
    policy.train()
    (trained,) = policy.model_inputs(batch)
    assert trained.shape == flat.shape and not torch.equal(trained, flat)
    policy.eval()
    (played,) = policy.model_inputs(batch)
    assert torch.equal(played, flat)


def test_weight_average_is_the_bias_corrected_mean() -> None:
    net = torch.nn.Linear(3, 2)
    avg = WeightAverage(net, decay=0.5)
    seen = []
    for k in range(3):
        with torch.no_grad():
            net.weight.fill_(float(k + 1))
        seen.append(net.weight.detach().clone())
        avg.update(net)
    # weights 0.5^2, 0.5^1, 0.5^0 (times 1 - decay), divided by 1 - 0.5^3
    expected = (0.25 * seen[0] + 0.5 * seen[1] + 1.0 * seen[2]) * 0.5 / (1 - 0.5**3)
    torch.testing.assert_close(avg.state_dict()["weight"], expected)


@pytest.mark.slow
def test_lerobot_train_saves_the_average_and_eval_can_play_it(mspacman_dataset: Path, tmp_path: Path) -> None:
    """lerobot-train calls `policy.update()` after each step: the average is saved beside the weights,
    and `play_ema` loads it in place of them; the saved Preprocessor holds the median background of the
    dataset's frames."""
    out = tmp_path / "run"
    flags = ("--policy.ema_decay=0.5", "--policy.augment_shift=4", "--policy.n_obs_steps=2")
    run_cli(train_command(mspacman_dataset, out, *flags), tmp_path)
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    (state,) = ckpt.glob("*swinplus_preprocessor.safetensors")
    meta = LeRobotDatasetMetadata("local/mspacman", root=mspacman_dataset)
    frames = sample_dataset_frames(meta, "observation.image", 512)
    assert torch.equal(load_file(str(state))["background"], compute_background(frames)[0])
    average = load_file(str(ckpt / EMA_FILE))
    trained = SwinPlusPolicy.from_pretrained(ckpt)
    params = dict(trained.named_parameters())
    assert set(average) == set(params)
    assert any(not torch.equal(average[n], p) for n, p in params.items())  # two steps: not the last weights
    played = SwinPlusPolicy.from_pretrained(ckpt, config=dataclasses.replace(trained.config, play_ema=True))
    for name, p in played.named_parameters():
        assert torch.equal(p, average[name]), name
    (ckpt / EMA_FILE).unlink()
    with pytest.raises(FileNotFoundError, match="ema.safetensors"):
        SwinPlusPolicy.from_pretrained(ckpt, config=played.config)
