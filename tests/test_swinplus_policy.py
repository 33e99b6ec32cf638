"""The swinplus policy: config validation, Eq. 6 loss, gradients, processors and save/load."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch
import torch.nn.functional as F
from lerobot.datasets import LeRobotDatasetMetadata
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot_fixtures import ACTIONS, make_config

from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy
from lerobot_swinplus.policy.processor_swinplus import SwinPlusPreprocessorStep


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"patch_size": (17, 13)}, "patch_size"),
        ({"num_heads": (3, 4)}, "num_heads"),
        ({"window_size": 0}, "window_size"),
        ({"embed_dims": (32, 64)}, "embed_dims"),
        ({"dropout": 1.5}, "dropout"),
        ({"depths": (3,)}, "depths"),
        ({"n_obs_steps": 0}, "n_obs_steps"),
        ({"max_pool_frames": 0}, "max_pool_frames"),
        ({"n_obs_steps": 2, "backbone": "dt"}, "n_obs_steps"),
        ({"token_norm": "batch"}, "token_norm"),
        ({"scheduler": "step"}, "scheduler"),
        ({"action_selection": "greedy"}, "action_selection"),
    ],
)
def test_invalid_config_raises(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        make_config(**kwargs)


def test_table3_defaults() -> None:
    cfg = make_config()
    assert cfg.input_size == (252, 234) and cfg.patch_size == (18, 13) and cfg.token_grid == (14, 18)
    assert cfg.embed_dims == (32, 128) and cfg.depths == (3, 3) and cfg.num_heads == (4, 4)
    assert cfg.window_size == 3 and cfg.dropout == 0.5 and cfg.optimizer_lr == 3e-4
    assert cfg.get_optimizer_preset().lr == 3e-4 and cfg.push_to_hub is False
    assert cfg.normalization_mapping["ACTION"].value == "IDENTITY"


@pytest.mark.parametrize("warmup", [None, 0.1])
def test_cosine_schedule_spans_the_run_whatever_its_steps(warmup: float | None) -> None:
    """Table 3 keeps a constant rate; "cosine" warms up over `scheduler_warmup` of `--steps` (2 % by
    default) and decays to lr / 100 at the last step, for a 100-step run and a 3,000-step run alike
    (lerobot builds it with the run's steps)."""
    assert make_config().get_scheduler_preset() is None
    extra = {} if warmup is None else {"scheduler_warmup": warmup}
    preset = make_config(scheduler="cosine", **extra).get_scheduler_preset()
    for steps in (100, 3000):
        opt = torch.optim.AdamW([torch.nn.Parameter(torch.zeros(1))], lr=3e-4)
        sched = preset.build(opt, steps)
        lrs = []
        for _ in range(steps + 1):
            lrs.append(opt.param_groups[0]["lr"])
            opt.step()
            sched.step()
        top = int((warmup or 0.02) * steps)
        # Rising over the warm-up, then lerobot's cosine of the step counted from 0 (to lr / 100).
        assert all(a < b for a, b in zip(lrs[: top - 1], lrs[1:top], strict=True))
        assert lrs[top] == pytest.approx(3e-4 * (0.01 + 0.99 * 0.5 * (1 + math.cos(math.pi * top / steps))))
        if warmup is None:  # a short warm-up ends at the peak
            assert max(lrs) > 0.99 * 3e-4 and lrs.index(max(lrs)) == top
        assert lrs[steps] == pytest.approx(3e-6)
        assert all(a >= b for a, b in zip(lrs[top:], lrs[top + 1 :], strict=False))


def test_scheduler_warmup_outside_0_1_is_refused() -> None:
    for bad in (-0.1, 1.0):
        with pytest.raises(ValueError, match="scheduler_warmup"):
            make_config(scheduler="cosine", scheduler_warmup=bad)


def test_fused_adamw_preset_makes_the_default_update() -> None:
    """The preset builds torch's fused AdamW; from the same start its steps match the unfused one."""
    from lerobot.optim import OptimizerConfig

    preset = make_config().get_optimizer_preset()
    assert OptimizerConfig.get_choice_name(type(preset)) == "swinplus_adamw"  # saved and parsed by name
    torch.manual_seed(0)
    start, grads = torch.randn(64, 8), [torch.randn(64, 8) for _ in range(5)]
    params = []
    for fused in (True, False):
        p = torch.nn.Parameter(start.clone())
        opt = make_config(optimizer_fused=fused).get_optimizer_preset().build([p])
        assert opt.defaults["fused"] is fused
        for g in grads:
            p.grad = g.clone()
            opt.step()
        params.append(p.detach())
    assert not torch.equal(params[0], start)
    torch.testing.assert_close(params[0], params[1], atol=1e-6, rtol=1e-5)


def test_table3_is_one_frame_with_layernorm() -> None:
    cfg = make_config()
    assert cfg.n_obs_steps == 1 and cfg.observation_delta_indices is None and cfg.token_norm == "layer"
    assert make_config(n_obs_steps=3).observation_delta_indices == [-2, -1, 0]
    assert cfg.action_delta_indices is None and cfg.reward_delta_indices is None


def test_stacked_frames_in_the_game_match_the_training_layout() -> None:
    """`select_action` queues frames: after `reset()` the first frame fills the stack (as lerobot's delta
    indices repeat an episode's first frame), then the frame before and the current one."""
    torch.manual_seed(0)
    policy = SwinPlusPolicy(make_config(n_obs_steps=2)).eval()
    assert policy.model.backbone.patch_encoder.proj.in_channels == 6
    frames = torch.randn(4, 2, 3, 252, 234)  # 4 decisions of a batch of 2 games
    policy.reset()
    logits = [policy.action_logits({"observation.image": f}) for f in frames]
    with torch.no_grad():
        for t in range(4):
            expect_prev = max(t - 1, 0)  # the delta index -1, clamped to the episode's first frame
            stacked = torch.stack([frames[expect_prev], frames[t]], 1)  # (B, 2, 3, H, W), training layout
            direct = torch.stack(policy.head_logits({"observation.image": stacked})).mean(0)
            # In the game the frames go through the conv unstacked: the same sum, other rounding.
            torch.testing.assert_close(logits[t], direct, rtol=1e-5, atol=1e-5)
    policy.reset()
    assert policy._frames == []


def test_no_token_norm_has_no_layernorm() -> None:
    policy = SwinPlusPolicy(make_config(token_norm="none"))
    assert not any(isinstance(m, torch.nn.LayerNorm) for m in policy.modules())
    assert any(isinstance(m, torch.nn.LayerNorm) for m in SwinPlusPolicy(make_config()).modules())


@pytest.mark.parametrize("backbone", ["vit", "dt"])
def test_no_token_norm_keeps_only_the_transformer_layernorms(backbone: str) -> None:
    """For ViT and DT, `token_norm=none` removes the patch encoder's and the heads' LayerNorms (as for
    Swin+); the pre-norm transformer blocks' two each (and DT's input norm) are the architecture's own."""

    def layernorms(policy: SwinPlusPolicy) -> set[str]:
        return {name for name, m in policy.named_modules() if isinstance(m, torch.nn.LayerNorm)}

    plain = layernorms(SwinPlusPolicy(make_config(backbone=backbone, token_norm="none")))
    normed = layernorms(SwinPlusPolicy(make_config(backbone=backbone)))
    blocks = {f"model.backbone.blocks.{i}.norm{j}" for i in range(6) for j in (1, 2)}
    assert plain == blocks | ({"model.backbone.norm"} if backbone == "dt" else set())
    patch = "model.backbone.patch_embed.norm" if backbone == "vit" else "model.backbone.frame_encoder.norm"
    assert normed - plain == {patch} | {f"model.heads.{k}.norm" for k in range(6)}


def test_raw_screens_are_refused_with_a_clear_message() -> None:
    policy = SwinPlusPolicy(make_config()).eval()
    with pytest.raises(ValueError, match="preprocessor"):
        policy.select_action({"observation.image": torch.rand(1, 3, 210, 160)})


def test_validate_features_errors() -> None:
    cfg = make_config()
    cfg.input_features = {}
    with pytest.raises(ValueError, match="image"):
        cfg.validate_features()
    with pytest.raises(ValueError, match="integer class-index"):
        make_config().set_dataset_feature_metadata(
            {"action": {"dtype": "float32", "shape": (1,), "names": ACTIONS}}
        )
    with pytest.raises(ValueError, match="names"):
        make_config().set_dataset_feature_metadata(
            {"action": {"dtype": "int64", "shape": (1,), "names": None}}
        )


def test_loss_weights_eq6() -> None:
    cfg = make_config()
    assert cfg.head_weights == [1.0, 0.5, 0.5, 1.0, 0.5, 0.5]  # 1/sqrt(4) for the 4 shifted blocks
    torch.manual_seed(0)
    policy = SwinPlusPolicy(cfg).eval()
    batch = {"observation.image": torch.randn(4, 3, 252, 234), "action": torch.tensor([0, 1, 2, 3])}
    loss, info = policy.forward(batch)
    logits = policy.head_logits(batch)
    expected = sum(
        w * F.cross_entropy(lg, batch["action"]) for w, lg in zip(cfg.head_weights, logits, strict=True)
    )
    assert torch.allclose(loss, expected, atol=1e-5)
    assert {f"loss_h{k}" for k in range(6)} | {f"acc_h{k}" for k in range(6)} | {"acc", "loss_total"} <= set(
        info
    )


def test_every_parameter_gets_a_gradient() -> None:
    torch.manual_seed(0)
    policy = SwinPlusPolicy(make_config()).train()
    batch = {"observation.image": torch.randn(4, 3, 252, 234), "action": torch.tensor([[0], [1], [2], [3]])}
    loss, _ = policy.forward(batch)
    loss.backward()
    for name, p in policy.named_parameters():
        assert p.grad is not None, name
        assert torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0, name


def test_select_action_shape_and_dtype() -> None:
    policy = SwinPlusPolicy(make_config()).eval()
    action = policy.select_action({"observation.image": torch.randn(3, 3, 252, 234)})
    assert action.shape == (3, 1) and action.dtype == torch.int64
    assert ((action >= 0) & (action < 4)).all()


def test_sampled_actions_follow_the_softmax(monkeypatch: pytest.MonkeyPatch) -> None:
    """`action_selection="sample"` draws each class about as often as the softmax of the chosen
    logits says; argmax always gives the most likely class."""
    probs = torch.tensor([0.1, 0.6, 0.3, 0.0])
    logits = probs.clamp_min(1e-9).log().expand(4000, -1)
    batch = {"observation.image": torch.zeros(4000, 3, 252, 234)}
    torch.manual_seed(0)
    for selection in ("argmax", "sample"):
        policy = SwinPlusPolicy(make_config(action_selection=selection)).eval()
        monkeypatch.setattr(policy, "action_logits", lambda _batch: logits)
        actions = policy.select_action(batch)[:, 0]
        share = torch.bincount(actions, minlength=4).float() / len(actions)
        expected = probs if selection == "sample" else torch.tensor([0.0, 1.0, 0.0, 0.0])
        assert torch.allclose(share, expected, atol=0.03), (selection, share)


def test_preprocessor_step_eq1() -> None:
    bg = torch.rand(3, 210, 160)
    step = SwinPlusPreprocessorStep(background=bg, mean=torch.zeros(3), std=torch.ones(3))
    out = step.observation({"observation.image": bg[None].clone()})["observation.image"]
    assert out.shape == (1, 3, 252, 234)
    assert out.abs().max() < 1e-6  # the background alone leaves nothing


def test_save_load_round_trip(mspacman_dataset: Path, tmp_path: Path) -> None:
    """make_policy from a dataset, save, reload: bit-identical actions and the same background."""
    meta = LeRobotDatasetMetadata("local/mspacman", root=mspacman_dataset)
    cfg = SwinPlusConfig(device="cpu")
    policy = make_policy(cfg, ds_meta=meta).eval()
    assert policy.config.action_names == ACTIONS
    pre, post = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    out = tmp_path / "pretrained_model"
    policy.save_pretrained(out)
    pre.save_pretrained(out)
    post.save_pretrained(out)

    from lerobot.datasets import LeRobotDataset

    frames = torch.stack(
        [LeRobotDataset("local/mspacman", root=mspacman_dataset)[i]["observation.image"] for i in range(8)]
    )
    with torch.no_grad():
        before = post(policy.select_action(pre({"observation.image": frames.clone()})))

    reloaded = SwinPlusPolicy.from_pretrained(out).eval()
    pre2, post2 = make_pre_post_processors(reloaded.config, pretrained_path=str(out))
    with torch.no_grad():
        after = post2(reloaded.select_action(pre2({"observation.image": frames.clone()})))
    assert torch.equal(before, after) and after.dtype == torch.int64 and after.shape == (8, 1)

    step, step2 = pre.steps[-1], pre2.steps[-1]
    assert torch.equal(step.background, step2.background) and step2.background.shape == (3, 210, 160)
    for name, p in policy.state_dict().items():
        assert torch.equal(p, reloaded.state_dict()[name]), name
    assert reloaded.config.action_names == ACTIONS


def test_cpu_resize_matches_torch_interpolate() -> None:
    """The OpenCV resize used on the CPU samples the same points as `F.interpolate`, and hands its
    channels-last layout on without a copy."""
    from lerobot_swinplus.policy.processor_swinplus import resize_bilinear

    x = torch.rand(5, 3, 210, 160) - 0.5
    ours = resize_bilinear(x, (252, 234))
    reference = F.interpolate(x, size=(252, 234), mode="bilinear", align_corners=False)
    assert ours.shape == reference.shape and ours.is_contiguous(memory_format=torch.channels_last)
    torch.testing.assert_close(ours, reference, rtol=0, atol=1e-4)


@pytest.mark.parametrize("n", [6, 32], ids=["inline", "over threads"])
def test_dynamic_objects_equals_subtract_resize_normalise(n: int) -> None:
    """The preprocessor's one-pass CPU path (normalise at the source size, then resize) equals Eq. 1
    in the paper's order through `F.interpolate`; a training batch's frames, split over threads, give
    exactly what one thread gives."""
    from lerobot_swinplus.policy.processor_swinplus import dynamic_objects

    torch.manual_seed(0)
    frames, background = torch.rand(n, 3, 210, 160), torch.rand(3, 210, 160)
    mean, std = torch.rand(3) - 0.5, torch.rand(3) + 0.1
    diff = F.interpolate(frames - background, size=(252, 234), mode="bilinear", align_corners=False)
    reference = (diff - mean[:, None, None]) / std[:, None, None]
    ours = dynamic_objects(frames, background, mean, std, (252, 234))
    assert ours.shape == reference.shape and ours.is_contiguous(memory_format=torch.channels_last)
    torch.testing.assert_close(ours, reference, rtol=0, atol=1e-4)  # 3.7e-5 seen
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        inline = dynamic_objects(frames, background, mean, std, (252, 234))
    finally:
        torch.set_num_threads(threads)
    assert torch.equal(ours, inline)
