"""Configuration of the `swinplus` policy (Park & Sung 2023, Table 3 defaults)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim.schedulers import CosineDecayWithWarmupSchedulerConfig
from lerobot.utils.constants import ACTION

from .action_choice import ACTION_SELECTIONS, class_names
from .optim_swinplus import FusedAdamWConfig, cosine_schedule
from .patch_embedding import TOKEN_NORMS
from .retired import install_retired_field_check

# Backbones behind the same Preprocessor and Action model (Table 4 of the paper).
BACKBONES = ("swinplus", "swin", "vit", "dt")
# "constant": Table 3's fixed learning rate. "cosine": a linear warm-up over `scheduler_warmup` of the
# run's steps, then cosine decay to `optimizer_lr / 100` at its last step (see get_scheduler_preset).
SCHEDULERS = ("constant", "cosine")
# torch.compile's modes ("max-autotune" needs frozen weights for its CPU GEMM templates: not for training).
COMPILE_MODES = ("default", "reduce-overhead", "max-autotune", "max-autotune-no-cudagraphs")
# Fields of the image backbones, and the value `dt` needs them at.
IMAGE_ONLY = dict(n_obs_steps=1, augment_shift=0)
POSITIVE_INTS = ("vit_dim", "vit_heads", "dt_context", "dt_dim", "dt_heads", "dt_return_horizon")
POSITIVE_INTS += ("background_frames", "n_obs_steps", "max_pool_frames")
# RGB screens: channels of one frame.
IN_CHANNELS = 3
# The additive attention mask of padded keys and of keys from other shift regions (Eq. 4-5), as in Swin.
MASK_VALUE = -100.0


def _pair(name: str, value: Any) -> tuple[int, int]:
    pair = isinstance(value, list | tuple) and len(value) == 2 and all(isinstance(v, int) for v in value)
    if not pair or min(value) < 1:
        raise ValueError(f"`{name}` must be a pair of positive ints (height, width), got {value!r}")
    return int(value[0]), int(value[1])


@PreTrainedConfig.register_subclass("swinplus")
@dataclass
class SwinPlusConfig(PreTrainedConfig):
    """Preprocessor + Swin Transformer+ + Action model, for discrete-action imitation from images.

    The number of classes and their names come from the dataset's `action` feature
    (int64, shape (1,), `names` = the action set in index order); `lerobot-train` fills them in
    through `set_dataset_feature_metadata`. Note that the paper's batch size (16) is a flag of
    `lerobot-train` itself (`--batch_size=16`), not of the policy.

    Args:
        backbone: `swinplus` (the paper's model), or a Table 4 comparison behind the same
            Preprocessor and Action model: `swin` (standard Swin: linear patch embedding, W-MSA /
            SW-MSA with reverse, no padding mask, shift floor(window/2)), `vit` (a ViT over the same
            patches) or `dt` (a Decision Transformer over the last `dt_context` frames). See
            docs/backbones.md.
        input_size: (H, W) of the preprocessed image fed to the Patch Encoder.
        patch_size: (H, W) of one patch; kernel = stride of the Patch Encoder convolution.
        embed_dims: token dimension of each stage; patch merging between stages multiplies it.
        depths: Swin+ blocks per stage, ordered plain / shift / shift+reverse.
        num_heads: attention heads per stage.
        window_size: window side in tokens.
        shift_size: cyclic shift in tokens; None = ceil(window_size / 2) as the paper argues
            (a shift of floor(W/2) would reproduce the original grouping after two blocks). 0 turns
            the shifts off (Table 4's shift-off row): the same blocks, heads, loss weights and
            padding mask, no roll, so only the augmentation the shifts give is taken away.
        mlp_ratio: hidden width of each block's MLP relative to the stage dim.
        dropout: dropout inside each Action model head, on its flattened tokens and on its hidden
            layer; the backbones have no dropout of their own besides `attn_dropout`.
        attn_dropout: dropout on attention weights.
        head_hidden_dim: hidden width of each Action model MLP head.
        token_norm: per-token normalisation in the patch encoder, the Swin+ / Swin blocks and the heads:
            `layer` (LayerNorm, as in Swin and Table 3) or `none`. After background removal most tokens
            are empty, and LayerNorm scales each of them to unit variance; see docs/quality.md. ViT and
            DT keep their transformer blocks' own LayerNorms either way.
        action_selection: how `select_action` turns the mean of the six heads' logits into a press:
            `argmax`, or `sample` (a draw from their softmax, torch's generator).
        background_frames: frames sampled from the dataset to build the background image (the paper's
            per-pixel median).
        max_pool_frames: the screens it was trained on, each the pixel-wise max of a decision's last N
            emulator frames (1: the last frame, as in an AGC release). Recorded, not applied: the env
            pools, and the `atari` env adopts this value from `--policy.path`'s config.
        vit_dim, vit_heads: token width and attention heads of the `vit` backbone (its depth is
            `sum(depths)`, so it has as many blocks and heads as Swin+).
        dt_context: frames (and returns-to-go, previous actions) in the `dt` backbone's context.
        dt_dim, dt_heads: token width and attention heads of the `dt` GPT (depth `sum(depths)`).
        dt_return_horizon: the `dt` return-to-go of step t is the sum of the next
            `dt_return_horizon` rewards (a horizon-truncated return, see docs/backbones.md).
        dt_return_scale: returns-to-go are divided by this before they are embedded.
        dt_action_dropout: probability that a past action of the `dt` context is withheld in training
            (the pad token) against copying the expert's last one; 1.0 withholds them in play too.
        n_obs_steps: frames the image backbones see (the current one last), stacked along the channels
            (1 = the paper's): in training from lerobot's delta indices, in play from a queue that
            `select_action` keeps (cleared by `reset`). One frame shows no motion; `dt` has `dt_context`.
        patch_hidden: a nonlinear `swinplus` Patch Encoder (0 = none, the paper's): a patch convolution
            `patch_hidden` wide + GELU + 1x1 to `embed_dims[0]` (`patch_embedding.PatchEncoder`).
        augment_shift: image augmentation in training: each sample's frames translated together by a
            random integer offset of up to this many pixels on each axis (0 = none, the paper's);
            never in play. Not for `dt`. See `training_options.random_shift`.
        ema_decay: keep an exponential moving average of the weights with this decay per step
            (0 = none), saved as `ema.safetensors` beside the weights.
        play_ema: load `ema.safetensors` instead of the trained weights (in lerobot-eval:
            `--policy.play_ema=true`).
        distill_mix: the share of each head's loss that is the KL divergence to the expert's values
            softened by `distill_temperature` (`distillation.py`; 0 = the one-hot cross-entropy alone,
            1 = the KL alone). Needs the dataset feature `expert.press_values` (agc-record's values).
        distill_temperature: the temperature of `softmax(values / T)`, in the values' units (points).
        action_names: the action set in class-index order (filled from the dataset).
        compile_inference: `torch.compile` the forward of `select_action` (pays at batch 1, not at
            lerobot-eval's batch 30 on 2 cores; docs/performance.md).
        compile_mode: torch.compile's `mode` for `compile_inference`.

    Fields that were measured and not adopted were retired (docs/quality.md names them and the git tag
    that keeps them); a saved `config.json` that holds one at its old default still loads
    (`retired.install_retired_field_check`).
    """

    n_obs_steps: int = 1

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            # The Preprocessor step does its own background subtraction and normalisation.
            "VISUAL": NormalizationMode.IDENTITY,
            # Class indices must stay integers: MEAN_STD / MIN_MAX would corrupt them.
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    backbone: str = "swinplus"

    # Table 3.
    input_size: tuple[int, int] = (252, 234)
    patch_size: tuple[int, int] = (18, 13)
    embed_dims: tuple[int, int] = (32, 128)
    depths: tuple[int, int] = (3, 3)
    num_heads: tuple[int, int] = (4, 4)
    window_size: int = 3
    shift_size: int | None = None
    mlp_ratio: float = 4.0
    dropout: float = 0.5
    attn_dropout: float = 0.0
    head_hidden_dim: int = 128
    token_norm: str = "layer"
    action_selection: str = "argmax"

    # Preprocessor.
    background_frames: int = 512
    max_pool_frames: int = 1

    # Comparison backbones (Table 4); the paper does not give their sizes.
    vit_dim: int = 64
    vit_heads: int = 4
    dt_context: int = 4
    dt_dim: int = 128
    dt_heads: int = 4
    dt_return_horizon: int = 32
    dt_return_scale: float = 100.0
    dt_action_dropout: float = 0.0

    # Beyond the paper (docs/quality.md): a hidden Patch Encoder layer (adopted), augmentation and a
    # weight average (ordinary training options, off by default).
    patch_hidden: int = 0
    augment_shift: int = 0
    ema_decay: float = 0.0
    play_ema: bool = False

    # Distillation of the expert's press values (issue 56: off until measured).
    distill_mix: float = 0.0
    distill_temperature: float = 10.0

    # Filled from the dataset's `action` feature.
    action_names: list[str] = field(default_factory=list)

    # Speed (the same model, computed faster): see the docstring. Mixed precision is lerobot's own
    # `--policy.use_amp` (bf16 on the CPU).
    compile_inference: bool = False
    compile_mode: str = "default"

    # Optimiser (Table 3: AdamW, lr 3e-4).
    optimizer_lr: float = 3e-4
    optimizer_weight_decay: float = 1e-2
    optimizer_grad_clip_norm: float = 10.0
    optimizer_fused: bool = True  # torch's fused AdamW kernel (same update, faster); False: its default
    scheduler: str = "constant"
    scheduler_warmup: float = 0.02  # "cosine": the share of the run's steps that warm the rate up

    # The hub is unreachable by default and training must not fail for want of a repo_id.
    push_to_hub: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.backbone not in BACKBONES:
            raise ValueError(f"`backbone` must be one of {BACKBONES}, got {self.backbone!r}")
        self.input_size = _pair("input_size", self.input_size)
        self.patch_size = _pair("patch_size", self.patch_size)
        for name in ("embed_dims", "depths", "num_heads"):
            value = getattr(self, name)
            if not (isinstance(value, list | tuple) and len(value) >= 1):
                raise ValueError(f"`{name}` must be a non-empty sequence, got {value!r}")
            setattr(self, name, tuple(int(v) for v in value))
        if not (len(self.embed_dims) == len(self.depths) == len(self.num_heads)):
            raise ValueError(
                f"`embed_dims`, `depths` and `num_heads` need one entry per stage, got "
                f"{self.embed_dims!r}, {self.depths!r}, {self.num_heads!r}"
            )
        for h, p, axis in zip(self.input_size, self.patch_size, ("height", "width"), strict=True):
            if h % p:
                raise ValueError(
                    f"`patch_size` {self.patch_size} must divide `input_size` {self.input_size} "
                    f"(the {axis} {h} is not a multiple of {p})"
                )
        if self.window_size < 1:
            raise ValueError(f"`window_size` must be >= 1, got {self.window_size}")
        if self.shift_size is not None and not (0 <= self.shift_size < max(self.window_size, 2)):
            raise ValueError(f"`shift_size` must be in [0, window_size), got {self.shift_size}")
        for stage, (dim, heads, depth) in enumerate(
            zip(self.embed_dims, self.num_heads, self.depths, strict=True)
        ):
            if dim < 1 or heads < 1 or depth < 1:
                raise ValueError(f"stage {stage}: dims, heads and depths must be >= 1")
            if dim % heads:
                raise ValueError(f"`num_heads[{stage}]`={heads} must divide `embed_dims[{stage}]`={dim}")
        for name in POSITIVE_INTS:
            if getattr(self, name) < 1:
                raise ValueError(f"`{name}` must be >= 1, got {getattr(self, name)}")
        for dim, heads in (("vit_dim", "vit_heads"), ("dt_dim", "dt_heads")):
            if getattr(self, dim) % getattr(self, heads):
                raise ValueError(f"`{heads}`={getattr(self, heads)} must divide `{dim}`={getattr(self, dim)}")
        if not 0.0 <= self.dt_action_dropout <= 1.0:
            raise ValueError(f"`dt_action_dropout` must be in [0, 1], got {self.dt_action_dropout}")
        if not 0 <= self.augment_shift < min(self.input_size) // 2:
            raise ValueError(
                f"`augment_shift` must be in [0, {min(self.input_size) // 2}), got {self.augment_shift}"
            )
        if not 0.0 <= self.distill_mix <= 1.0:
            raise ValueError(f"`distill_mix` must be in [0, 1], got {self.distill_mix}")
        if self.distill_temperature <= 0:
            raise ValueError(f"`distill_temperature` must be > 0, got {self.distill_temperature}")
        if self.dt_return_scale <= 0:
            raise ValueError(f"`dt_return_scale` must be > 0, got {self.dt_return_scale}")
        for stage in range(1, len(self.embed_dims)):
            # Patch merging concatenates 2x2 neighbours: the dim grows 4x (32 -> 128).
            if self.embed_dims[stage] != 4 * self.embed_dims[stage - 1]:
                raise ValueError(
                    f"`embed_dims[{stage}]` must be 4 x embed_dims[{stage - 1}] (patch merging), got "
                    f"{self.embed_dims!r}"
                )
        if self.patch_hidden < 0:
            raise ValueError(f"`patch_hidden` must be >= 0, got {self.patch_hidden}")
        if self.patch_hidden and self.backbone != "swinplus":
            raise ValueError(f"`patch_hidden` needs backbone `swinplus`, got {self.backbone!r}")
        for name in ("dropout", "ema_decay", "scheduler_warmup"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"`{name}` must be in [0, 1), got {getattr(self, name)}")
        for name, choices in (
            ("token_norm", TOKEN_NORMS),
            ("action_selection", ACTION_SELECTIONS),
            ("scheduler", SCHEDULERS),
            ("compile_mode", COMPILE_MODES),
        ):
            if getattr(self, name) not in choices:
                raise ValueError(f"`{name}` must be one of {choices}, got {getattr(self, name)!r}")
        for name, plain in IMAGE_ONLY.items():
            if self.backbone == "dt" and getattr(self, name) != plain:
                raise ValueError(
                    f"`{name}`={getattr(self, name)} is for the image backbones: the Decision Transformer "
                    f"(`dt`) reads its own context of `dt_context` past frames and actions; leave it at {plain}"
                )

    # ---- derived quantities -------------------------------------------------------------------
    @property
    def token_grid(self) -> tuple[int, int]:
        """(rows, cols) of the first stage's token grid, e.g. (14, 18) for Table 3."""
        return self.input_size[0] // self.patch_size[0], self.input_size[1] // self.patch_size[1]

    @property
    def effective_shift(self) -> int:
        return self.shift_size if self.shift_size is not None else -(-self.window_size // 2)

    @property
    def num_block_outputs(self) -> int:
        return sum(self.depths)

    @property
    def num_classes(self) -> int:
        return len(self.action_names)

    @property
    def head_weights(self) -> list[float]:
        """Eq. 6 weights, one per block output in stage-major order: 1 for the first block of a
        stage, 1/sqrt(N) for the shifted (augmented) blocks, N = number of augmented features."""
        n_aug = sum(d - 1 for d in self.depths)
        w_aug = 1.0 / n_aug**0.5 if n_aug else 0.0
        return [1.0 if n == 0 else w_aug for d in self.depths for n in range(d)]

    @property
    def image_key(self) -> str:
        return next(iter(self.image_features))

    # ---- lerobot hooks ------------------------------------------------------------------------
    def set_dataset_feature_metadata(self, features: dict[str, dict]) -> None:
        """Called by `make_policy` with the dataset's feature spec: take the action set from it."""
        self.action_names = class_names(features.get(ACTION))

    def validate_features(self) -> None:
        if not self.image_features:
            raise ValueError("swinplus needs an image input feature (e.g. `observation.image`), found none")
        if len(self.image_features) > 1:
            raise ValueError(f"swinplus takes one image input, got {list(self.image_features)}")
        shape = self.image_features[self.image_key].shape
        if len(shape) != 3 or shape[0] != IN_CHANNELS:
            raise ValueError(
                f"image feature `{self.image_key}` must be ({IN_CHANNELS}, H, W), got {tuple(shape)}"
            )
        act = self.action_feature
        if act is None or act.type is not FeatureType.ACTION or tuple(act.shape) != (1,):
            raise ValueError(f"swinplus needs an `action` output feature of shape (1,), got {act}")
        if self.num_classes < 2:
            raise ValueError(f"`action_names` must list at least 2 classes, got {self.action_names!r}")

    def get_optimizer_preset(self) -> FusedAdamWConfig:
        return FusedAdamWConfig(
            lr=self.optimizer_lr,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
            fused=self.optimizer_fused,
        )

    def get_scheduler_preset(self) -> CosineDecayWithWarmupSchedulerConfig | None:
        if self.scheduler == "constant":
            return None
        return cosine_schedule(self.optimizer_lr, self.scheduler_warmup)

    # The `dt` backbone reads a context of past frames and actions, and the rewards from the
    # context's first step to `dt_return_horizon` steps after the current one (for the returns-to-go).
    # The others see the current frame and the `n_obs_steps - 1` before it. Indices are in frames of
    # the dataset.
    @property
    def context_indices(self) -> list[int]:
        return list(range(1 - self.dt_context, 1))

    @property
    def observation_delta_indices(self) -> list[int] | None:
        if self.backbone == "dt":
            return self.context_indices
        return list(range(1 - self.n_obs_steps, 1)) if self.n_obs_steps > 1 else None

    @property
    def action_delta_indices(self) -> list[int] | None:
        return self.context_indices if self.backbone == "dt" else None

    @property
    def reward_delta_indices(self) -> list[int] | None:
        if self.backbone != "dt":
            return None
        return list(range(1 - self.dt_context, self.dt_return_horizon))


install_retired_field_check("swinplus")
