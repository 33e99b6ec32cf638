"""The backbone a `SwinPlusConfig` names: the paper's Swin Transformer+ (section 3.2), or one of the
Table 4 comparisons (`swin`, `vit`, `dt`) behind the same Preprocessor and Action model. Each backbone
returns one output per block, `(B, H, W, C)`, and exposes `out_dims` and `out_grids` per block."""

from torch import nn

from .backbone_dt import DecisionTransformerBackbone
from .backbone_swinplus import SwinPlusBackbone
from .backbone_vit import ViTBackbone
from .configuration_swinplus import IN_CHANNELS, MASK_VALUE, SwinPlusConfig


def make_backbone(config: SwinPlusConfig) -> nn.Module:
    """The backbone named by `config.backbone`; each exposes `out_dims` and `out_grids` per block."""
    # The image backbones see `n_obs_steps` frames stacked along the channels.
    channels = IN_CHANNELS * (config.n_obs_steps if config.backbone != "dt" else 1)
    common = dict(in_channels=channels, input_size=config.input_size, patch_size=config.patch_size)
    swin = dict(
        embed_dims=config.embed_dims,
        depths=config.depths,
        num_heads=config.num_heads,
        window=config.window_size,
        mlp_ratio=config.mlp_ratio,
        attn_dropout=config.attn_dropout,
        mask_value=MASK_VALUE,
        norm=config.token_norm,
    )
    if config.backbone == "swinplus":
        return SwinPlusBackbone(
            **common,
            **swin,
            shift=config.effective_shift,
            patch_hidden=config.patch_hidden,
        )
    if config.backbone == "swin":
        # Standard Swin: shift floor(W/2), no padding mask (the padded grid is attended as real
        # tokens), linear patch embedding, W-MSA / SW-MSA with reverse.
        return SwinPlusBackbone(
            **common,
            **swin,
            shift=max(config.window_size // 2, 1),
            use_padding_mask=False,
            block_order="swin",
            patch_embedding="linear",
        )
    depth = config.num_block_outputs
    if config.backbone == "vit":
        return ViTBackbone(
            **common,
            dim=config.vit_dim,
            depth=depth,
            num_heads=config.vit_heads,
            mlp_ratio=config.mlp_ratio,
            attn_dropout=config.attn_dropout,
            norm=config.token_norm,
        )
    return DecisionTransformerBackbone(
        **common,
        frame_dim=config.embed_dims[0],
        dim=config.dt_dim,
        depth=depth,
        num_heads=config.dt_heads,
        context=config.dt_context,
        num_actions=config.num_classes,
        mlp_ratio=config.mlp_ratio,
        attn_dropout=config.attn_dropout,
        norm=config.token_norm,
    )
