"""The Table 4 backbones behind the same Preprocessor and Action model: swinplus, swin, vit, dt."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from lerobot_fixtures import make_config, run_cli, train_command

from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy
from lerobot_swinplus.policy.backbone_swinplus import SwinPlusBackbone

BACKBONES = ["swinplus", "swin", "vit", "dt"]


def make_batch(cfg: SwinPlusConfig, b: int = 4, seed: int = 0) -> dict[str, torch.Tensor]:
    """A preprocessed training batch in the layout lerobot's delta indices give each backbone."""
    g = torch.Generator().manual_seed(seed)
    if cfg.backbone != "dt":
        return {
            "observation.image": torch.randn(b, 3, *cfg.input_size, generator=g),
            "action": torch.randint(0, 4, (b, 1), generator=g),
        }
    k, n_r = len(cfg.observation_delta_indices), len(cfg.reward_delta_indices)
    pad = torch.zeros(b, k, dtype=torch.bool)
    pad[0, :2] = True  # the first sample starts its episode mid-context
    return {
        "observation.image": torch.randn(b, k, 3, *cfg.input_size, generator=g),
        "observation.image_is_pad": pad,
        "action": torch.randint(0, 4, (b, k, 1), generator=g),
        "next.reward": (torch.rand(b, n_r, 1, generator=g) < 0.3).float() * 10,
        "next.reward_is_pad": torch.zeros(b, n_r, dtype=torch.bool),
    }


def test_invalid_backbone_raises() -> None:
    with pytest.raises(ValueError, match="`backbone`.*'resnet'"):
        make_config("resnet")
    with pytest.raises(ValueError, match="`vit_heads`=3 must divide `vit_dim`=64"):
        make_config("vit", vit_heads=3)
    with pytest.raises(ValueError, match="`dt_context` must be >= 1"):
        make_config("dt", dt_context=0)


@pytest.mark.parametrize("backbone", BACKBONES)
def test_forward_shapes_and_gradients(backbone: str) -> None:
    torch.manual_seed(0)
    cfg = make_config(backbone)
    policy = SwinPlusPolicy(cfg).train()
    batch = make_batch(cfg)
    features = policy.model.backbone(*policy.model_inputs(batch))
    assert len(features) == len(policy.model.heads) == cfg.num_block_outputs == 6
    for f, dim, grid in zip(
        features, policy.model.backbone.out_dims, policy.model.backbone.out_grids, strict=True
    ):
        assert f.shape == (4, *grid, dim)
    loss, info = policy.forward(batch)
    assert torch.isfinite(loss) and {f"acc_h{k}" for k in range(6)} <= info.keys()
    loss.backward()
    for name, p in policy.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, name
    policy.eval().reset()
    action = policy.select_action({"observation.image": torch.randn(3, 3, *cfg.input_size)})
    assert action.shape == (3, 1) and action.dtype == torch.int64


def test_swin_is_the_standard_arrangement() -> None:
    """`swin`: linear embedding, plain / SW-MSA-with-reverse alternation, shift floor(3/2) = 1,
    padded tokens attended like real ones; `swinplus` keeps the shifted order and masks padding."""
    swin = SwinPlusPolicy(make_config("swin")).model.backbone
    plus = SwinPlusPolicy(make_config("swinplus")).model.backbone
    assert isinstance(swin, SwinPlusBackbone)
    assert type(swin.patch_encoder).__name__ == "LinearPatchEmbedding"
    assert type(plus.patch_encoder).__name__ == "PatchEncoder"
    stage = swin.stages[0]
    assert [b.mode for b in stage] == ["plain", "reverse", "plain"]
    assert [b.shift for b in stage] == [0, 1, 0] and stage[1].preceding_shifts == 0
    # 14 rows pad to 15: Swin+ masks the padded row in its plain block, standard Swin does not.
    assert stage[0].attn_mask is None and plus.stages[0][0].attn_mask is not None
    assert [b.mode for b in plus.stages[0]] == ["plain", "shift", "reverse"]


def test_swin_blocks_keep_the_token_order() -> None:
    """Standard Swin rolls back after the shifted attention: with attention and MLP made
    identity, a `swin` stage returns its input unchanged, where Swin+'s shift block does not."""
    for backbone, expect_same in (("swin", True), ("swinplus", False)):
        stage = SwinPlusPolicy(make_config(backbone)).model.backbone.stages[0]
        x = torch.randn(1, 14, 18, 32)
        with torch.no_grad():
            for block in stage:
                for lin in (block.attn.proj, block.mlp[3]):
                    lin.weight.zero_()
                    lin.bias.zero_()
            y = stage[1](x)
        assert torch.equal(y, x) == expect_same, backbone


def test_dt_prediction_ignores_the_future() -> None:
    """Causality: changing the frame, return or action of context step j changes no state
    output before j (and the frame does change the output at j)."""
    torch.manual_seed(0)
    cfg = make_config("dt")
    policy = SwinPlusPolicy(cfg).eval()
    frames, returns, actions, pad = policy.dt_training_inputs(make_batch(cfg))
    base = policy.model.backbone.state_outputs(frames, returns, actions, pad)
    for j in range(1, cfg.dt_context):
        f2, r2, a2 = frames.clone(), returns.clone(), actions.clone()
        f2[:, j] += 1.0
        r2[:, j:] += 5.0
        a2[:, j:] = (a2[:, j:] + 1) % 4
        out = policy.model.backbone.state_outputs(f2, r2, a2, pad)
        for b0, b1 in zip(base, out, strict=True):
            torch.testing.assert_close(b0[:, :j], b1[:, :j], rtol=0, atol=1e-6)
            assert not torch.allclose(b0[:, j], b1[:, j])
    # The current step's own action is the label: it is not an input.
    a3 = actions.clone()
    a3[:, -1] = (a3[:, -1] + 1) % 4
    for b0, b1 in zip(base, policy.model.backbone.state_outputs(frames, returns, a3, pad), strict=True):
        torch.testing.assert_close(b0, b1, rtol=0, atol=0)
    # Only past and current frames are loaded from the dataset.
    assert max(cfg.observation_delta_indices) == 0 and max(cfg.action_delta_indices) == 0


def test_dt_returns_to_go_from_rewards() -> None:
    """R_k = sum of rewards k .. k + horizon - 1 inside the episode, scaled."""
    cfg = make_config("dt", dt_context=3, dt_return_horizon=2, dt_return_scale=10.0)
    policy = SwinPlusPolicy(cfg)
    batch = make_batch(cfg, b=1)
    batch["next.reward"] = torch.tensor([[[10.0], [0.0], [50.0], [200.0]]])
    batch["next.reward_is_pad"] = torch.tensor([[False, False, False, True]])
    returns = policy.dt_training_inputs(batch)[1]
    torch.testing.assert_close(returns, torch.tensor([[1.0, 5.0, 5.0]]))


def test_dt_inference_context_matches_training_layout() -> None:
    """`select_action` step by step gives the logits of the same context laid out as training
    would (pad before the episode start, past actions, every return = target_return)."""
    torch.manual_seed(0)
    cfg = make_config("dt")
    policy = SwinPlusPolicy(cfg).eval()
    policy.target_return.fill_(2.5)
    frames = torch.randn(6, 1, 3, *cfg.input_size)
    policy.reset()
    chosen = [policy.select_action({"observation.image": f}) for f in frames]
    k = cfg.dt_context
    t = 5  # the last step: its context is steps 2..5
    ctx = frames[t - k + 1 : t + 1, 0][None]
    acts = torch.cat([*chosen[t - k + 1 : t], torch.zeros(1, 1, dtype=torch.long)], 1)
    logits = policy.model(ctx, torch.full((1, k), 2.5), acts, torch.zeros(1, k, dtype=torch.bool))
    assert torch.stack(logits).mean(0).argmax(-1).item() == chosen[t].item()
    # At step 1 only one past step exists: k - 2 pad steps.
    policy.reset()
    a0 = policy.select_action({"observation.image": frames[0]})
    _ = policy.select_action({"observation.image": frames[1]})
    ctx = torch.cat([frames[1]] * (k - 2) + [frames[0], frames[1]])[None]
    pad = torch.tensor([[True] * (k - 2) + [False, False]])
    acts = torch.cat([torch.zeros(1, k - 2, dtype=torch.long), a0, torch.zeros(1, 1, dtype=torch.long)], 1)
    direct = torch.stack(policy.model(ctx, torch.full((1, k), 2.5), acts, pad)).mean(0).argmax(-1)
    policy.reset()
    policy.select_action({"observation.image": frames[0]})
    assert policy.select_action({"observation.image": frames[1]}).item() == direct.item()


def test_dt_action_dropout_as_trained_and_as_played() -> None:
    """`dt_action_dropout` against the copycat problem: in training a share of the context's past
    actions is withheld (embedded as the action pad token), none in play below 1.0; at 1.0 every
    action is withheld both ways, so the logits no longer depend on the actions at all, and the
    context played step by step is the context trained on."""
    torch.manual_seed(0)
    with pytest.raises(ValueError, match="`dt_action_dropout` must be in \\[0, 1\\], got 1.5"):
        make_config("dt", dt_action_dropout=1.5)
    half = SwinPlusPolicy(make_config("dt", dt_action_dropout=0.5))
    actions = torch.randint(0, 4, (2000, 4))
    withheld = half.train().withheld(actions)
    assert 0.45 < (withheld == -1).float().mean().item() < 0.55
    assert torch.equal(withheld[withheld >= 0], actions[withheld >= 0])
    assert torch.equal(half.eval().withheld(actions), actions)  # play shows the policy's own actions
    # A withheld action is the action pad token: the same input tokens as a padded step's action.
    backbone = half.model.backbone
    frames, returns, acts, pad = half.dt_training_inputs(make_batch(half.config, b=2))
    step = backbone.tokens(frames, returns, torch.full_like(acts, -1), pad)
    torch.testing.assert_close(
        step[:, 2::3],
        backbone.norm(backbone.pad_tokens[2] + backbone.timestep_embed[:, :-1]).expand_as(step[:, 2::3]),
    )

    cfg = make_config("dt", dt_action_dropout=1.0)
    policy = SwinPlusPolicy(cfg).eval()
    batch = make_batch(cfg, b=2)
    other = {**batch, "action": (batch["action"] + 1) % 4}
    for mode in (policy.train, policy.eval):
        mode()
        inputs = policy.model_inputs(batch)
        assert bool((inputs[2] == -1).all())
    policy.eval()
    for a, b in zip(policy.head_logits(batch), policy.head_logits(other), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    # Played step by step, the context is the trained one: the same frames, pad and withheld actions.
    k = cfg.dt_context
    screens = torch.randn(k, 1, 3, *cfg.input_size)
    policy.reset()
    for f in screens[:-1]:
        policy.select_action({"observation.image": f})
    played = policy.dt_inference_inputs(screens[-1])
    trained = policy.model_inputs(
        {
            "observation.image": screens[:, 0][None],
            "observation.image_is_pad": torch.zeros(1, k, dtype=torch.bool),
            "action": torch.randint(0, 4, (1, k, 1)),
            "next.reward": torch.zeros(1, len(cfg.reward_delta_indices), 1),
        }
    )
    assert torch.equal(played[0], trained[0]) and torch.equal(played[2], trained[2])
    assert torch.equal(played[3], trained[3])


@pytest.mark.parametrize("backbone", BACKBONES)
def test_save_load_round_trip(backbone: str, tmp_path: Path) -> None:
    torch.manual_seed(0)
    cfg = make_config(backbone)
    policy = SwinPlusPolicy(cfg).train()
    policy.forward(make_batch(cfg))  # dt: sets target_return
    policy.eval()
    policy.save_pretrained(tmp_path)
    assert json.loads((tmp_path / "config.json").read_text())["backbone"] == backbone
    reloaded = SwinPlusPolicy.from_pretrained(tmp_path).eval()
    state, state2 = policy.state_dict(), reloaded.state_dict()
    assert state.keys() == state2.keys()
    for name, p in state.items():
        assert torch.equal(p, state2[name]), name
    if backbone == "dt":
        assert reloaded.target_return.item() == policy.target_return.item() > 0
    frames = torch.randn(4, 2, 3, *cfg.input_size)
    policy.reset()
    reloaded.reset()
    for f in frames:
        a, b = (
            policy.select_action({"observation.image": f}),
            reloaded.select_action({"observation.image": f}),
        )
        assert torch.equal(a, b)


@pytest.mark.slow
@pytest.mark.parametrize("backbone", ["swin", "vit", "dt"])
def test_lerobot_train_each_backbone(backbone: str, mspacman_dataset: Path, tmp_path: Path) -> None:
    """A few real `lerobot-train` steps; for `dt`, lerobot's delta indices build the context, and
    the checkpoint then plays through `lerobot-eval --env.type=atari`."""
    out = tmp_path / "run"
    log = run_cli(train_command(mspacman_dataset, out, f"--policy.backbone={backbone}", log_freq=1), tmp_path)
    assert "loss_h0:" in log and "acc_h5:" in log
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((ckpt / "config.json").read_text())["backbone"] == backbone
    if backbone != "dt":
        return
    from safetensors import safe_open

    with safe_open(ckpt / "model.safetensors", "pt") as f:  # the game's return target travels with it
        assert "target_return" in f.keys()  # noqa: SIM118 (safe_open has no __contains__)
    eval_dir = tmp_path / "eval"
    run_cli(
        [
            "lerobot-eval",
            f"--policy.path={ckpt}",
            "--env.type=atari",
            "--env.max_episode_steps=30",
            "--eval.n_episodes=1",
            "--eval.batch_size=1",
            "--policy.device=cpu",
            f"--output_dir={eval_dir}",
        ],
        tmp_path,
    )
    info = json.loads((eval_dir / "eval_info.json").read_text())
    assert len(info["per_task"][0]["metrics"]["sum_rewards"]) == 1


def test_heldout_contexts_match_lerobot_delta_loading(mspacman_dataset: Path) -> None:
    """validation's one-read-per-frame contexts equal `LeRobotDataset(delta_timestamps=...)` items."""
    from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.feature_utils import get_delta_indices

    from lerobot_swinplus.jobs.validation import episode_context_batches

    cfg = make_config("dt", dt_return_horizon=5)
    meta = LeRobotDatasetMetadata("local/mspacman", root=mspacman_dataset)
    delta = resolve_delta_timestamps(cfg, meta)
    eps = [1, 2]  # two episodes: contexts must not cross their boundary
    reference = LeRobotDataset("local/mspacman", root=mspacman_dataset, episodes=eps, delta_timestamps=delta)
    plain = LeRobotDataset("local/mspacman", root=mspacman_dataset, episodes=eps)
    indices = get_delta_indices(delta, meta.fps)
    batches = list(episode_context_batches(plain, indices, batch_size=7))
    assert sum(len(b["action"]) for b in batches) == len(reference)
    i = 0
    for batch in batches:
        for j in range(len(batch["action"])):
            item = reference[i]
            for key in ("observation.image", "action", "next.reward"):
                assert torch.equal(batch[key][j], item[key]), (i, key)
                assert torch.equal(batch[f"{key}_is_pad"][j], item[f"{key}_is_pad"]), (i, key)
            i += 1
    assert any(b["observation.image_is_pad"].any() for b in batches)  # episode starts were padded
    assert any(b["next.reward_is_pad"].any() for b in batches)  # and episode ends


def test_heldout_frame_stacks_match_lerobot_delta_loading(mspacman_dataset: Path) -> None:
    """With `n_obs_steps=2` the image has deltas and the action none: both as lerobot loads them."""
    from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.feature_utils import get_delta_indices

    from lerobot_swinplus.jobs.validation import episode_context_batches

    cfg = make_config(n_obs_steps=2)
    meta = LeRobotDatasetMetadata("local/mspacman", root=mspacman_dataset)
    delta = resolve_delta_timestamps(cfg, meta)
    assert set(delta) == {"observation.image"}
    reference = LeRobotDataset("local/mspacman", root=mspacman_dataset, delta_timestamps=delta)
    plain = LeRobotDataset("local/mspacman", root=mspacman_dataset)
    batches = list(episode_context_batches(plain, get_delta_indices(delta, meta.fps), batch_size=5))
    items = [reference[i] for i in range(len(reference))]
    got = {
        k: torch.cat([b[k] for b in batches])
        for k in ("observation.image", "observation.image_is_pad", "action")
    }
    assert len(got["action"]) == len(items)
    for i, item in enumerate(items):
        for key in got:
            assert torch.equal(got[key][i], item[key]), (i, key)
