"""The Swin+ backbone: shapes, masks, padding, shift order."""

from __future__ import annotations

import pytest
import torch

from lerobot_swinplus.policy import backbone_swinplus
from lerobot_swinplus.policy.backbone_swinplus import SwinPlusBackbone, SwinPlusBlock, block_modes
from lerobot_swinplus.policy.swin_ops import (
    build_attention_mask,
    pad_grid,
    padded_size,
    padding_indicator,
    window_partition,
    window_reverse,
)

TABLE3 = dict(
    in_channels=3,
    input_size=(252, 234),
    patch_size=(18, 13),
    embed_dims=(32, 128),
    depths=(3, 3),
    num_heads=(4, 4),
    window=3,
    shift=2,
)


def identity_block(block: SwinPlusBlock) -> SwinPlusBlock:
    """Zero the attention and MLP output projections: the residual passes the input through."""
    with torch.no_grad():
        for lin in (block.attn.proj, block.mlp[3]):
            lin.weight.zero_()
            lin.bias.zero_()
    return block


def test_block_order() -> None:
    assert block_modes(3) == ("plain", "shift", "reverse")
    assert block_modes(1) == ("plain",)
    assert block_modes(4) == ("plain", "shift", "shift", "reverse")


def test_shapes_table3() -> None:
    model = SwinPlusBackbone(**TABLE3).eval()
    outs = model(torch.randn(2, 3, 252, 234))
    assert [tuple(o.shape) for o in outs] == [(2, 14, 18, 32)] * 3 + [(2, 7, 9, 128)] * 3
    assert model.grids == [(14, 18), (7, 9)]


def test_shapes_non_default_grid() -> None:
    # 7x5 tokens: pads to 9x6 with window 3; merging an odd grid pads it to 8x6 -> 4x3.
    model = SwinPlusBackbone(3, (56, 40), (8, 8), (16, 64), (2, 3), (2, 4), window=3, shift=2).eval()
    outs = model(torch.randn(1, 3, 56, 40))
    assert [tuple(o.shape) for o in outs] == [(1, 7, 5, 16)] * 2 + [(1, 4, 3, 64)] * 3


def test_window_partition_round_trip() -> None:
    x = torch.randn(2, 6, 9, 5)
    w = window_partition(x, 3)
    assert w.shape == (2, 6, 9, 5)
    assert torch.equal(w[0, 0], x[0, :3, :3].reshape(9, 5))  # first window, row-major
    assert torch.equal(window_reverse(w, 3, 6, 9), x)


def test_padding_handler_eq3() -> None:
    assert padded_size(14, 3) == 15 and padded_size(18, 3) == 18 and padded_size(7, 3) == 9
    x = torch.randn(1, 14, 18, 4)
    p = pad_grid(x, 3)
    assert p.shape == (1, 15, 18, 4) and torch.equal(p[:, :14], x) and not p[:, 14:].any()


def test_padding_indicator_moves_with_the_shift() -> None:
    pad = padding_indicator(14, 18, 3, shift=0)
    assert pad.shape == (15, 18) and pad[14].all() and not pad[:14].any()
    rolled = padding_indicator(14, 18, 3, shift=2)
    assert rolled[12].all() and rolled.sum() == 18  # row 14 moved to row 12


def test_mask_values_eq4_eq5() -> None:
    # Grid 4x3, window 3, no shift: padded to 6x3, two windows; window 1 holds row 3 (real) and
    # rows 4-5 (padding). Keys in padding get -100, everything else 0.
    mask = build_attention_mask(4, 3, 3, shift=0)
    assert mask.shape == (2, 9, 9)
    assert not mask[0].any()
    assert torch.all(mask[1][:, 3:] == -100) and torch.all(mask[1][:, :3] == 0)
    # With a shift the padded keys still get exactly -100 (shift mask is 0 there), never -200.
    shifted = build_attention_mask(14, 18, 3, shift=2)
    assert set(shifted.unique().tolist()) == {-100.0, 0.0}


def test_mask_is_built_once(monkeypatch: pytest.MonkeyPatch) -> None:
    model = SwinPlusBackbone(**TABLE3).eval()

    def fail(*args, **kwargs):
        raise AssertionError("mask rebuilt in forward")

    monkeypatch.setattr(backbone_swinplus, "build_attention_mask", fail)
    model(torch.randn(1, 3, 252, 234))
    assert model.stages[0][1].attn_mask is not None  # cached on the module ...
    assert not any(k.endswith("attn_mask") for k in model.state_dict())  # ... and not saved


@pytest.mark.parametrize("mode", ["plain", "shift", "reverse"])
@pytest.mark.parametrize("grid", [(14, 18), (7, 9)])
def test_padding_gets_no_attention(mode: str, grid: tuple[int, int], monkeypatch: pytest.MonkeyPatch) -> None:
    torch.manual_seed(0)
    h, w = grid
    block = SwinPlusBlock(32, 4, grid, 3, 2, mode, preceding_shifts=1).eval()
    # Large random qkv bias: without the mask, real queries would attend strongly to padded keys.
    with torch.no_grad():
        block.attn.qkv.bias.normal_(0, 3.0)
    x = torch.randn(2, h, w, 32)
    block.attn.keep_weights = True
    ref = block(x)
    weights = block.attn.last_weights  # (B, nW, heads, N, N)
    # (nW, N): True where the key is padding, in the block's (possibly rolled) window layout.
    pad = window_partition(padding_indicator(h, w, 3, block.shift)[None, :, :, None], 3)[0, :, :, 0]
    assert pad.any()
    # Real queries (padded queries are cropped away) on padded keys.
    real_query_pad_key = (~pad)[:, :, None] & pad[:, None, :]  # (nW, N, N)
    on_padding = weights.masked_select(real_query_pad_key[None, :, None].expand_as(weights))
    assert on_padding.numel() > 0 and on_padding.max().item() < 1e-30

    # Fill the padding with other values of a token's scale (what LayerNorm outputs) instead of
    # zeros: the real tokens' output must not change. (-100 is finite: values large enough to
    # give scores of ~100 would leak, which is why padding is zero-filled after the norm.)
    def noisy_pad(t: torch.Tensor, window: int) -> torch.Tensor:
        out = torch.randn(
            t.shape[0], padded_size(t.shape[1], window), padded_size(t.shape[2], window), t.shape[3]
        )
        out[:, : t.shape[1], : t.shape[2]] = t
        return out

    block.attn.keep_weights = False
    monkeypatch.setattr(backbone_swinplus, "pad_grid", noisy_pad)
    assert torch.allclose(block(x), ref, atol=1e-5)

    if block.shift and grid == (14, 18):
        # Here the single padded row rolls into the shift mask's middle region, so the shift mask
        # alone already isolates it; the control below is informative for the other cases.
        return
    # Control: without the padding mask the same values do leak into real tokens.
    leaky = SwinPlusBlock(32, 4, grid, 3, 2, mode, use_padding_mask=False, preceding_shifts=1).eval()
    leaky.load_state_dict(block.state_dict())
    monkeypatch.setattr(backbone_swinplus, "pad_grid", pad_grid)
    clean = leaky(x)
    monkeypatch.setattr(backbone_swinplus, "pad_grid", noisy_pad)
    assert not torch.allclose(leaky(x), clean, atol=1e-3)


def test_shift_order() -> None:
    """(a) keeps the order, (b) is the cyclic shift roll(-s) of (a), (c) restores (a)'s order."""
    model = SwinPlusBackbone(**TABLE3).eval()
    x = torch.randn(2, 14, 18, 32)
    blocks = [identity_block(b) for b in model.stages[0]]
    a = blocks[0](x)
    b = blocks[1](a)
    c = blocks[2](b)
    assert torch.equal(a, x)
    assert torch.equal(b, torch.roll(a, shifts=(-2, -2), dims=(1, 2)))
    assert not torch.equal(b, a)
    assert torch.equal(c, a)


def test_shift_changes_windows() -> None:
    """With real attention, block (b) attends over other token groups than (a)."""
    torch.manual_seed(0)
    plain = SwinPlusBlock(32, 4, (14, 18), 3, 2, "plain").eval()
    shifted = SwinPlusBlock(32, 4, (14, 18), 3, 2, "shift").eval()
    shifted.load_state_dict(plain.state_dict())
    x = torch.randn(1, 14, 18, 32)
    undo = torch.roll(shifted(x), shifts=(2, 2), dims=(1, 2))
    assert not torch.allclose(undo, plain(x), atol=1e-4)


def test_fused_attention_matches_explicit() -> None:
    torch.manual_seed(0)
    model = SwinPlusBackbone(**TABLE3).eval()
    x = torch.randn(2, 3, 252, 234)
    fused = model(x)
    for blocks in model.stages:
        for block in blocks:
            block.attn.fused = False
    explicit = model(x)
    for f, e in zip(fused, explicit, strict=True):
        assert torch.allclose(f, e, atol=1e-5)


def test_eval_bias_cache_follows_the_parameters() -> None:
    """The cached bias + mask (no-grad path) equals the computed one, and a changed bias table
    (load_state_dict, an optimiser step) is picked up at the next call."""
    from lerobot_swinplus.policy.backbone_swinplus import SwinPlusBlock

    torch.manual_seed(0)
    block = SwinPlusBlock(32, 4, (14, 18), 3, 2, "shift").eval()
    x = torch.randn(2, 14, 18, 32)
    with torch.enable_grad():  # the uncached path
        uncached = block(x).detach()
    with torch.no_grad():
        first = block(x)
        torch.testing.assert_close(first, uncached, rtol=1e-6, atol=1e-6)
        torch.testing.assert_close(block(x), first, rtol=0, atol=0)
        state = {k: v.clone() for k, v in block.state_dict().items()}
        state["attn.relative_position_bias_table"] += 1.0
        block.load_state_dict(state)
        changed = block(x)
    fresh = SwinPlusBlock(32, 4, (14, 18), 3, 2, "shift").eval()
    fresh.load_state_dict(state)
    with torch.enable_grad():  # the uncached path
        reference = fresh(x)
    torch.testing.assert_close(changed, reference.detach(), rtol=1e-6, atol=1e-6)
    assert not torch.allclose(changed, first)


def test_shift_off_keeps_the_blocks_and_the_padding_mask_and_never_rolls(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """`shift_size=0` (Table 4's shift-off row): the same blocks, parameters, heads and loss weights,
    each block's mask the plain block's padding mask, and no roll anywhere: only the shifts go."""
    from lerobot_fixtures import make_config

    from lerobot_swinplus import SwinPlusConfig, SwinPlusPolicy

    on = SwinPlusPolicy(make_config()).model
    off_config = make_config(shift_size=0)
    off = SwinPlusPolicy(off_config).model
    assert {k: v.shape for k, v in on.state_dict().items()} == {
        k: v.shape for k, v in off.state_dict().items()
    }
    assert off_config.head_weights == make_config().head_weights
    for blocks_on, blocks_off in zip(on.backbone.stages, off.backbone.stages, strict=True):
        assert [b.mode for b in blocks_off] == [b.mode for b in blocks_on] == ["plain", "shift", "reverse"]
        plain_mask = blocks_on[0].attn_mask  # the padding mask alone (Eq. 4-5 without shift regions)
        assert plain_mask is not None and bool((plain_mask != 0).any())
        for block in blocks_off:
            assert block.shift == 0 and torch.equal(block.attn_mask, plain_mask)
        # With the shifts on, the shifted blocks' masks differ (shift regions, rolled padding).
        assert not torch.equal(blocks_on[1].attn_mask, plain_mask)

    calls = []
    real_roll = torch.roll

    def counting_roll(*args, **kwargs):
        calls.append(kwargs.get("shifts", args[1] if len(args) > 1 else None))
        return real_roll(*args, **kwargs)

    monkeypatch.setattr(backbone_swinplus.torch, "roll", counting_roll)
    x = torch.randn(2, 3, 252, 234)
    off.backbone.eval()(x)
    assert calls == []
    on.backbone.eval()(x)
    assert len(calls) == 2 * 6  # per stage: shift block 3 rolls (in, out, keep), reverse 3 (in, out, back)
    with pytest.raises(ValueError, match=r"`shift_size` must be in \[0, window_size\), got -1"):
        SwinPlusConfig(shift_size=-1)
