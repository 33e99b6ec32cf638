"""The additions beyond the paper: the empty-board background, the Patch Encoder's extra layers,
training augmentation, the weight average, play hysteresis."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets import LeRobotDatasetMetadata
from lerobot_fixtures import SMALL, make_config, make_mspacman_dataset, play_frames, run_cli
from safetensors.torch import load_file

from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy
from lerobot_swinplus.policy.action_choice import choose, opposite_classes
from lerobot_swinplus.policy.processor_swinplus import (
    compute_background,
    make_swinplus_pre_post_processors,
    sample_dataset_frames,
)
from lerobot_swinplus.policy.training_extras import (
    EMA_FILE,
    WeightAverage,
    drop_history,
    keyframe_weights,
    random_shift,
    travel_weights,
)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"augment_shift": -1}, "augment_shift"),
        ({"augment_shift": 117}, "augment_shift"),
        ({"augment_shift": 2, "backbone": "dt"}, "augment_shift"),
        ({"ema_decay": 1.0}, "ema_decay"),
        ({"reverse_margin": -0.5}, "reverse_margin"),
        ({"reverse_margin": 1.0, "action_selection": "sample"}, "reverse_margin"),
        ({"background": "mean"}, "background"),
        ({"patch_stem": -1}, "patch_stem"),
        ({"patch_hidden": -8}, "patch_hidden"),
        ({"patch_hidden": 64, "backbone": "vit"}, "patch_hidden"),
        ({"travel_weight": 0.0}, "travel_weight"),
        ({"travel_weight": 2.0, "backbone": "dt"}, "travel_weight"),
        ({"travel_horizon": 0}, "travel_horizon"),
        ({"keyframe_weight": -1.0}, "keyframe_weight"),
        ({"keyframe_weight": 3.0, "backbone": "dt"}, "keyframe_weight"),
        ({"history_dropout": 1.0, "n_obs_steps": 2}, "history_dropout"),
        ({"history_dropout": 0.5}, "history_dropout"),  # one frame: no history to drop
        ({"history_dropout": 0.5, "backbone": "dt"}, "history_dropout"),
        ({"history_gap": 0, "n_obs_steps": 2}, "history_gap"),
        ({"history_gap": 2}, "history_gap"),  # one frame: no history to space out
    ],
)
def test_invalid_values_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        make_config(**kwargs)


def training_batch(root: Path, cfg: SwinPlusConfig) -> tuple[SwinPlusPolicy, dict]:
    """The policy `make_policy` builds from `cfg` for the dataset at `root`, and all of that dataset's
    frames as one preprocessed batch, read with the delta indices lerobot-train reads for `cfg`."""
    from lerobot.datasets import LeRobotDataset
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    meta = LeRobotDatasetMetadata("local/mspacman", root=root)
    dataset = LeRobotDataset(
        "local/mspacman", root=root, delta_timestamps=resolve_delta_timestamps(cfg, meta)
    )
    policy = make_policy(cfg, ds_meta=meta).eval()
    pre, _ = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    return policy, pre(torch.utils.data.default_collate([dataset[i] for i in range(len(dataset))]))


def test_travel_weight_weighs_the_frames_without_points_ahead(tmp_path: Path) -> None:
    """With `travel_weight`, lerobot's reward delta indices give each frame its own reward and the next
    `travel_horizon - 1` within its episode; a frame whose window holds no points weighs `travel_weight`
    against 1 for the others, the batch's weights rescaled to mean 1. At 1.0 no rewards are read."""
    rewards = np.zeros(24, np.float32)
    rewards[[2, 12]] = 10.0  # 12 opens the second episode: frames 9-11 of the first see no points
    make_mspacman_dataset(tmp_path / "ds", n_frames=24, n_episodes=2, rewards=rewards)
    travel = [True] * 24
    for i in [*range(0, 3), *range(12, 13)]:
        travel[i] = False
    assert make_config().reward_delta_indices is None
    cfg = make_config(travel_weight=3.0, travel_horizon=4)
    assert cfg.reward_delta_indices == [0, 1, 2, 3]
    policy, batch = training_batch(tmp_path / "ds", cfg)
    weights = travel_weights(batch["next.reward"], batch["next.reward_is_pad"], 3.0)
    expected = torch.tensor([3.0 if t else 1.0 for t in travel])
    torch.testing.assert_close(weights, expected / expected.mean())
    with torch.no_grad():
        weighted, _ = policy.forward(batch, reduction="none")
        policy.config.travel_weight = 1.0
        unweighted, _ = policy.forward(batch, reduction="none")
    torch.testing.assert_close(weighted, unweighted * weights)


def test_keyframe_weight_weighs_the_frames_where_the_press_changes(tmp_path: Path) -> None:
    """With `keyframe_weight`, lerobot's action delta indices give each frame the press before its own;
    a frame whose press differs from it weighs `keyframe_weight`, an episode's first frame never (its
    press before is padding), the batch's weights rescaled to mean 1; the label stays the frame's own
    press, as in the source recording, frame by frame."""
    make_mspacman_dataset(tmp_path / "ds", n_frames=48, n_episodes=2)
    _, source, _ = play_frames(48)  # the presses the dataset was written from
    starts = {0, 24}
    key = [t not in starts and source[t] != source[t - 1] for t in range(48)]
    assert any(key) and any(source[t] != source[t - 1] for t in starts - {0}), "fixture has no test case"
    assert make_config().action_delta_indices is None
    cfg = make_config(keyframe_weight=3.0)
    assert cfg.action_delta_indices == [-1, 0]
    policy, batch = training_batch(tmp_path / "ds", cfg)
    assert policy.targets(batch).tolist() == source.tolist()
    weights = keyframe_weights(batch["action"].reshape(48, 2), batch["action_is_pad"], 3.0)
    expected = torch.tensor([3.0 if k else 1.0 for k in key])
    torch.testing.assert_close(weights, expected / expected.mean())
    with torch.no_grad():
        weighted, _ = policy.forward(batch, reduction="none")
        policy.config.keyframe_weight = 1.0
        own = {**batch, "action": batch["action"][:, -1]}  # the labels alone, as without keyframe_weight
        unweighted, _ = policy.forward(own, reduction="none")
        with pytest.raises(ValueError, match=r"expected 1 action\(s\) per sample"):
            policy.forward(batch)  # two presses per sample where the config asks for one
        policy.config.travel_weight = 2.0  # the rewards were not read: refused, not trained unweighted
        with pytest.raises(ValueError, match="next.reward"):
            policy.forward({k: v for k, v in own.items() if not k.startswith("next.reward")})
    torch.testing.assert_close(weighted, unweighted * weights)


def test_patch_encoder_layers_round_trip(tmp_path: Path) -> None:
    """The default encoder is the paper's single convolution, with no parameter of the extra layers;
    with them, they have the asked widths and are saved and reloaded exactly (that the frames still go
    in unstacked: tests/test_fast_paths.py)."""
    torch.manual_seed(0)
    plain = SwinPlusPolicy(make_config(**SMALL)).model.backbone.patch_encoder
    assert plain.stem is None and plain.out is None
    policy = SwinPlusPolicy(make_config(**SMALL, patch_stem=4, patch_hidden=16)).eval()
    encoder = policy.model.backbone.patch_encoder
    assert (
        encoder.stem.out_channels == 4 and encoder.proj.out_channels == 16 and encoder.out.out_channels == 8
    )
    policy.save_pretrained(tmp_path)
    reloaded = SwinPlusPolicy.from_pretrained(tmp_path)
    assert (reloaded.config.patch_stem, reloaded.config.patch_hidden) == (4, 16)
    state = reloaded.state_dict()
    assert state.keys() == policy.state_dict().keys()
    for name, p in policy.state_dict().items():
        assert torch.equal(p, state[name]), name


FLOOR, WALL, SPRITE = (0.0, 0.11, 0.53), (0.89, 0.44, 0.44), (0.82, 0.64, 0.29)  # ALE's colours


def test_empty_background_drops_late_eaten_pellets_that_the_median_keeps() -> None:
    """A 20-frame board: a wall, a pellet eaten after 16 frames (in the median), one eaten after 4,
    and a corridor that a sprite crosses. The empty board has only the wall, in on-screen colours."""
    frames = torch.tensor(FLOOR)[None, :, None, None].repeat(20, 1, 3, 4)  # (T, 3, H, W)
    frames[:, :, 0, 0] = torch.tensor(WALL)
    frames[:16, :, 1, 1] = torch.tensor(WALL)  # pellets are drawn in the walls' colour
    frames[:4, :, 1, 2] = torch.tensor(WALL)
    frames[:7, :, 2, 3] = torch.tensor(SPRITE)
    median, _, _ = compute_background(frames)
    empty, mean, std = compute_background(frames, "empty")
    assert torch.equal(median[:, 1, 1], torch.tensor(WALL)) and torch.equal(
        median[:, 1, 2], torch.tensor(FLOOR)
    )
    expected = torch.tensor(FLOOR)[:, None, None].repeat(1, 3, 4)
    expected[:, 0, 0] = torch.tensor(WALL)
    assert torch.equal(empty, expected)
    assert torch.allclose(mean, (frames - empty).mean(dim=(0, 2, 3))) and (std > 0).all()
    with pytest.raises(ValueError, match="'mode'"):
        compute_background(frames, "mode")


def test_each_empty_pixel_is_a_colour_the_screen_showed(mspacman_dataset: Path) -> None:
    """On real Ms. Pac-Man frames: the processors lerobot-train builds take the empty board from the
    dataset, each pixel a whole colour that pixel had on screen (not a mix of channels)."""
    config = make_config(background="empty")
    meta = LeRobotDatasetMetadata("local/mspacman", root=mspacman_dataset)
    pre, _ = make_swinplus_pre_post_processors(config, dataset_meta=meta)
    background = pre.steps[-1].background
    frames = sample_dataset_frames(meta, config.image_key, config.background_frames)
    assert torch.equal(background, compute_background(frames, "empty")[0])
    assert not torch.equal(background, compute_background(frames)[0])
    on_screen = (frames == background).all(dim=1).any(dim=0)  # (H, W)
    assert on_screen.all()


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


def test_drop_history_replaces_a_samples_earlier_frames_by_its_current_one() -> None:
    x = torch.rand(400, 9, 6, 5)  # three stacked 3-channel frames per sample
    out = drop_history(x, 3, 0.3, torch.Generator().manual_seed(0))
    assert torch.equal(drop_history(x, 3, 0.0), x) and torch.equal(drop_history(x[:, :3], 1, 0.9), x[:, :3])
    still = torch.tensor([torch.equal(o, s[6:].repeat(3, 1, 1)) for o, s in zip(out, x, strict=True)])
    kept = torch.tensor([torch.equal(o, s) for o, s in zip(out, x, strict=True)])
    assert bool((still ^ kept).all())  # each sample is one or the other, whole
    assert torch.equal(out[:, 6:], x[:, 6:])  # the current frame is never touched
    assert 0.2 < still.float().mean() < 0.4


def test_augmentation_only_in_training() -> None:
    torch.manual_seed(0)
    policy = SwinPlusPolicy(make_config(n_obs_steps=2, augment_shift=4, history_dropout=0.5))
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
    and `play_ema` loads it in place of them. `--policy.background=empty` reaches the saved Preprocessor."""
    out = tmp_path / "run"
    run_cli(
        [
            "lerobot-train",
            "--policy.type=swinplus",
            "--policy.ema_decay=0.5",
            "--policy.augment_shift=4",
            "--policy.history_dropout=0.5",
            "--policy.background=empty",
            "--policy.n_obs_steps=2",
            "--dataset.repo_id=local/mspacman",
            f"--dataset.root={mspacman_dataset}",
            "--policy.device=cpu",
            f"--output_dir={out}",
            "--steps=2",
            "--batch_size=4",
            "--num_workers=0",
            "--save_freq=2",
        ],
        tmp_path,
    )
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    (state,) = ckpt.glob("*swinplus_preprocessor.safetensors")
    meta = LeRobotDatasetMetadata("local/mspacman", root=mspacman_dataset)
    frames = sample_dataset_frames(meta, "observation.image", 512)
    assert torch.equal(load_file(str(state))["background"], compute_background(frames, "empty")[0])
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


def test_opposites_follow_the_names() -> None:
    assert opposite_classes(["UP", "RIGHT", "LEFT", "DOWN"]).tolist() == [3, 2, 1, 0]
    assert opposite_classes(["NOOP", "UP", "DOWN"]).tolist() == [-1, 2, 1]


def test_reversal_within_the_margin_keeps_the_last_press() -> None:
    opposite = opposite_classes(["UP", "RIGHT", "LEFT", "DOWN"])
    previous = torch.tensor([1, 1, 1, 0])  # RIGHT, RIGHT, RIGHT, UP
    logits = torch.tensor(
        [
            [0.0, 1.0, 1.5, 0.0],  # LEFT leads RIGHT by 0.5: a reversal inside the margin -> RIGHT
            [0.0, 1.0, 3.0, 0.0],  # LEFT by 2.0: a clear reversal -> LEFT
            [2.0, 1.0, 0.0, 0.0],  # UP after RIGHT is a turn, not a reversal -> UP
            [0.0, 0.0, 0.0, 0.1],  # DOWN after UP by 0.1 -> UP
        ]
    )
    assert choose(logits, "argmax", previous, opposite, margin=1.0).tolist() == [1, 2, 0, 0]
    assert choose(logits, "argmax", previous, opposite, margin=0.0).tolist() == [2, 2, 0, 3]
    assert choose(logits, "argmax", None, opposite, margin=1.0).tolist() == [2, 2, 0, 3]


def test_select_action_holds_reversals_per_game_until_reset() -> None:
    """The last press is kept per game across `select_action` calls and forgotten by `reset`."""
    policy = SwinPlusPolicy(make_config(reverse_margin=1.0)).eval()
    right, left_by_half, left_by_two = [0.0, 1.0, 0.0, 0.0], [0.0, 1.0, 1.5, 0.0], [0.0, 0.0, 2.0, 0.0]
    scripted = [
        torch.tensor([right, left_by_two]),  # game 0 presses RIGHT, game 1 LEFT
        torch.tensor(
            [left_by_half, right]
        ),  # game 0: LEFT inside the margin -> RIGHT; game 1: RIGHT by the margin -> RIGHT
        torch.tensor([left_by_half, left_by_half]),  # after reset: no last press -> LEFT, LEFT
    ]
    policy.action_logits = lambda batch: scripted.pop(0)
    frame = {"observation.image": torch.zeros(2, 3, 252, 234)}
    assert policy.select_action(frame)[:, 0].tolist() == [1, 2]
    assert policy.select_action(frame)[:, 0].tolist() == [1, 1]
    policy.reset()
    assert policy.select_action(frame)[:, 0].tolist() == [2, 2]
