"""Each fast path of issue 22 against the path it replaces: the compiled inference forward, bf16
autocast, the inference memo for unchanged games, and the main job's choice of them."""

from __future__ import annotations

import pytest
import torch
from lerobot_fixtures import SMALL, make_config

from lerobot_swinplus import SwinPlusPolicy
from lerobot_swinplus.jobs import recipes
from lerobot_swinplus.policy.modeling_swinplus import mean_logits
from lerobot_swinplus.policy.swin_ops import window_softmax


def _batch(b: int, cfg) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    return {
        "observation.image": torch.randn(b, cfg.n_obs_steps, 3, *cfg.input_size, generator=g),
        "action": torch.randint(0, 4, (b, 1), generator=g),
    }


def _pair(**kwargs) -> tuple[SwinPlusPolicy, SwinPlusPolicy]:
    """An eager policy and one with `kwargs`, same weights."""
    torch.manual_seed(0)
    eager = SwinPlusPolicy(make_config(**SMALL, dropout=0.0))
    fast = SwinPlusPolicy(make_config(**SMALL, dropout=0.0, **kwargs))
    fast.load_state_dict(eager.state_dict())
    return eager, fast


def test_compiled_inference_matches_eager() -> None:
    """`compile_inference` gives the eager logits and leaves the state dict (the checkpoint's keys)."""
    eager, fast = _pair(compile_inference=True)
    assert fast.state_dict().keys() == eager.state_dict().keys()
    frame = {"observation.image": _batch(8, eager.config)["observation.image"][:, -1]}
    for policy in (eager, fast):
        policy.eval().reset()
    with torch.inference_mode():
        torch.testing.assert_close(
            fast.action_logits(frame), eager.action_logits(frame), rtol=1e-5, atol=1e-5
        )


def test_bf16_autocast_loss_stays_close_to_fp32() -> None:
    """lerobot's `--policy.use_amp` runs the forward under bf16 autocast; the loss stays within 2 % of
    fp32's, and every gradient is finite (the cross-entropy is taken in fp32)."""
    torch.manual_seed(0)
    policy = SwinPlusPolicy(make_config(**SMALL, dropout=0.0)).train()
    batch = _batch(16, policy.config)
    loss32, _ = policy.forward(batch)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        loss16, info = policy.forward(batch)
    assert loss16.dtype == torch.float32
    assert abs(loss16.item() - loss32.item()) < 0.02 * loss32.item()
    loss16.backward()
    assert all(torch.isfinite(p.grad).all() for p in policy.parameters())


def test_unchanged_games_reuse_their_logits_and_only_the_others_run(monkeypatch: pytest.MonkeyPatch) -> None:
    """In a batch of games, a game whose stacked input repeats its last step's (a finished game frozen
    by lerobot-eval, a frozen board) is not run again; every game's logits and actions equal a fresh
    full-batch forward's."""
    torch.manual_seed(0)
    policy = SwinPlusPolicy(make_config(**SMALL)).eval()
    rows: list[int] = []
    forward = policy.model.forward
    # Two frames reach the backbone as a tuple of (B, 3, H, W): count the games of the newest.
    monkeypatch.setattr(policy.model, "forward", lambda x: rows.append(len(x[-1])) or forward(x))
    g = torch.Generator().manual_seed(2)
    frames = [torch.randn(4, 3, *policy.config.input_size, generator=g) for _ in range(5)]
    for t in range(2, 5):
        frames[t][:2] = frames[1][:2]  # games 0 and 1 stand still from step 1 on
    policy.reset()
    with torch.inference_mode():
        got = [policy.action_logits({"observation.image": f}) for f in frames]
        for t in range(1, 5):
            stacked = torch.stack([frames[max(t - 1, 0)], frames[t]], 1).flatten(1, 2)
            want = forward(stacked)
            torch.testing.assert_close(got[t], mean_logits(want), rtol=1e-5, atol=1e-5)
    # Games 0 and 1 have the input (frame 1, frame 1) from step 2 on: steps 3 and 4 skip them.
    assert rows == [4, 4, 4, 2, 2]
    policy.reset()
    assert policy._memo is None


def test_main_job_asks_for_bf16_only_on_bf16_hardware(monkeypatch: pytest.MonkeyPatch) -> None:
    """bf16 autocast where the CPU has AMX or AVX-512 BF16, not without (emulated bf16 was measured
    10x slower than fp32); never the compiled step, which bought nothing after its compilation on
    either kind of CPU (docs/performance.md)."""
    for amx, avx512_bf16 in ((False, False), (True, False), (False, True)):
        monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda v=amx: v, raising=False)
        monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda v=avx512_bf16: v, raising=False)
        args = recipes.fast_training_args("cpu")
        if amx or avx512_bf16:
            assert args == ("--policy.use_amp=true",)
        else:
            assert args == ()


def test_one_frame_memo_and_no_memo_in_training_mode() -> None:
    """With one frame a game is skipped as soon as its frame repeats; in training mode (dropout) every
    game is run and nothing is kept."""
    torch.manual_seed(0)
    policy = SwinPlusPolicy(make_config(**{**SMALL, "n_obs_steps": 1})).eval()
    frame = torch.randn(3, 3, *policy.config.input_size)
    later = frame.clone()
    later[2] += 1.0
    with torch.inference_mode():
        first = policy.action_logits({"observation.image": frame})
        second = policy.action_logits({"observation.image": later})
        torch.testing.assert_close(second[:2], first[:2])
        torch.testing.assert_close(second, mean_logits(policy.model(later)), rtol=1e-5, atol=1e-5)
        policy.train()
        policy.action_logits({"observation.image": later})
        assert policy._memo is None


@pytest.mark.parametrize(
    ("backbone", "layers"),
    [("swinplus", {}), ("swinplus", {"patch_hidden": 16}), ("swin", {}), ("vit", {})],
)
def test_backbones_take_the_frames_unstacked(backbone: str, layers: dict) -> None:
    """Every block's output from the frames as a tuple equals the one from their channel stack (the
    conv and the linear patch embedding are linear in the channels, so each frame meets its slice; with
    the Patch Encoder's extra layers, its first layer is)."""
    torch.manual_seed(0)
    norm = "layer" if backbone == "vit" else "none"
    model = SwinPlusPolicy(
        make_config(**{**SMALL, "token_norm": norm, **layers}, backbone=backbone)
    ).model.backbone.eval()
    frames = tuple(torch.randn(2, 3, *SMALL["input_size"]) for _ in range(2))
    with torch.no_grad():
        unstacked = model(frames)
        stacked = model(torch.cat(frames, dim=1))
    assert len(unstacked) == len(stacked)
    for got, want in zip(unstacked, stacked, strict=True):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)


def test_cpu_inference_attention_runs_explicit_and_training_fused(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without autograd on the CPU the window attention skips SDPA (slower there on small windows) and
    gives its output; with autograd it goes through SDPA."""
    torch.manual_seed(0)
    model = SwinPlusPolicy(make_config(**SMALL)).model.backbone.eval()
    calls: list[int] = []
    sdpa = torch.nn.functional.scaled_dot_product_attention
    monkeypatch.setattr(
        torch.nn.functional, "scaled_dot_product_attention", lambda *a, **k: calls.append(1) or sdpa(*a, **k)
    )
    x = torch.randn(2, 6, *SMALL["input_size"])
    with torch.no_grad():
        explicit = model(x)
    assert calls == []
    fused = model(x)
    assert len(calls) == sum(len(blocks) for blocks in model.stages)
    for e, f in zip(explicit, fused, strict=True):
        torch.testing.assert_close(e, f.detach(), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("n", [9, 49])
def test_window_softmax_matches_softmax_and_keeps_autograd(n: int) -> None:
    """The decomposed softmax of CPU inference equals aten's on 3 x 3 and 7 x 7 window rows, masked
    entries (-100) included, and with autograd on it is aten's softmax, gradient and all."""
    g = torch.Generator().manual_seed(0)
    scores = torch.randn(3, 5, 4, n, n, generator=g) * 4
    scores[..., 1::3] = -100.0  # a masked key in every third column
    with torch.no_grad():
        fast = window_softmax(scores)
    assert not fast.requires_grad
    torch.testing.assert_close(fast, scores.softmax(-1), rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(fast.sum(-1), torch.ones(3, 5, 4, n), rtol=1e-6, atol=1e-6)
    leaf = scores.clone().requires_grad_(True)
    weights = window_softmax(leaf)
    assert weights.grad_fn is not None and "Softmax" in type(weights.grad_fn).__name__
