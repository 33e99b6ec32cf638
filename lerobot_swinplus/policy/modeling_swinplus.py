"""The `swinplus` policy: Swin Transformer+ backbone + Action model (one head per block).

Head `k` (stage-major, k = 0..5 for Table 3) reads block k's output:
    k = 0 stage 1 (a) plain     k = 3 stage 2 (a) plain
    k = 1 stage 1 (b) shift     k = 4 stage 2 (b) shift
    k = 2 stage 1 (c) reverse   k = 5 stage 2 (c) reverse
The loss is Eq. 6: the sum of the heads' cross-entropies, weighted 1 for each stage's first block
and 1/sqrt(N) for the N = 4 augmented (shifted) ones. The paper writes Eq. 6 as a squared
difference but its text, which we follow, says categorical cross-entropy. With `distill_mix` each
head's term also holds the KL divergence to the expert's values (`distillation.py`).

`config.backbone` swaps the backbone for a Table 4 comparison (`swin`, `vit`, `dt`); the
Preprocessor, the Action model (one head per block) and the weighted loss stay the same. The `dt`
backbone reads a context of frames, returns-to-go and previous actions: from LeRobot's delta
indices in training, from a queue of the episode's past steps in `select_action`.
"""

from pathlib import Path
from typing import Any

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION
from torch import Tensor, nn

from .action_choice import choose, mean_logits
from .action_head import ActionHead
from .backbones import make_backbone
from .configuration_swinplus import IN_CHANNELS, SwinPlusConfig
from .distillation import head_losses, require_values, value_targets
from .model_card import make_model_card
from .training_options import WeightAverage, load_average, random_shift

__all__ = ["SwinPlusModel", "SwinPlusPolicy", "mean_logits"]

REWARD = "next.reward"


class SwinPlusModel(nn.Module):
    """Backbone + Action model: backbone inputs -> list of logits `(B, K)`, one per block.

    For the image backbones the input is the preprocessed image `(B, 3, H, W)`; for `dt` it is
    `(frames, returns, actions, pad)` as documented in `DecisionTransformerBackbone.tokens`.
    """

    def __init__(self, config: SwinPlusConfig):
        super().__init__()
        self.backbone = make_backbone(config)
        self.heads = nn.ModuleList(
            ActionHead(
                dim,
                grid,
                config.head_hidden_dim,
                config.num_classes,
                config.dropout,
                config.token_norm,
            )
            for dim, grid in zip(self.backbone.out_dims, self.backbone.out_grids, strict=True)
        )

    def forward(self, *inputs: Tensor) -> list[Tensor]:
        return [head(f) for head, f in zip(self.heads, self.backbone(*inputs), strict=True)]


class SwinPlusPolicy(PreTrainedPolicy):
    """Paper's model as a LeRobot policy. Input `observation.image` after the swinplus preprocessor
    (`(B, 3, 252, 234)` float); output one action class index per sample, `(B, 1)` int64."""

    config_class = SwinPlusConfig
    name = "swinplus"

    def __init__(self, config: SwinPlusConfig, **kwargs: Any):
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.model = SwinPlusModel(config)
        self.register_buffer("head_weights", torch.tensor(config.head_weights), persistent=False)
        if config.backbone == "dt":
            # The return-to-go the agent asks for in the game: the largest (scaled) horizon return
            # seen in training. A persistent buffer, so it travels in model.safetensors.
            self.register_buffer("target_return", torch.zeros(()))
        self._ema = WeightAverage(self.model, config.ema_decay) if config.ema_decay else None
        self._context: list[tuple[Tensor, Tensor]] = []  # dt at inference: (frame, action) per past step
        self._frames: list[Tensor] = []  # n_obs_steps > 1 at inference: the last frames, oldest first
        # `compile_inference`: the inference forward as one graph, wrapped at its first call. A bound
        # method, not a module: a compiled module assigned here would join the state dict.
        self._compiled_forward: Any = None
        # Inference memo (see `repeated_inputs`): the last step's logits per game, and for how many
        # steps in a row each game's newest frame has equalled the one before.
        self._memo: Tensor | None = None
        self._memo_frame: Tensor | None = None  # n_obs_steps = 1: the last frame (no queue to read it from)
        self._still: Tensor | None = None

    def generate_model_card(
        self,
        dataset_repo_id: str,
        model_type: str,
        license: str | None,
        tags: list[str] | None,
        cfg: Any = None,
        dataset_meta: Any = None,
    ) -> Any:
        """The card `push_model_to_hub` writes (lerobot's template knows nothing of this policy)."""
        steps = getattr(cfg, "steps", None)
        return make_model_card(
            self.config, dataset_repo_id, {"steps": steps} if steps else None, license=license
        )

    def get_optim_params(self) -> Any:
        return self.parameters()

    def update(self) -> None:
        """Called by lerobot-train after every optimiser step: the weight average's update."""
        if self._ema is not None:
            self._ema.update(self.model)

    def _save_pretrained(self, save_directory: Path, state_dict: dict[str, Tensor] | None = None) -> None:
        """lerobot's save, plus the weight average (`ema.safetensors`) when `ema_decay` keeps one."""
        super()._save_pretrained(save_directory, state_dict=state_dict)
        if self._ema is not None:
            self._ema.save(Path(save_directory), prefix="model.")

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path: str | Path, **kwargs: Any) -> "SwinPlusPolicy":
        """lerobot's load; with `play_ema` the weight average replaces the trained weights."""
        policy = super().from_pretrained(pretrained_name_or_path, **kwargs)
        if policy.config.play_ema:
            load_average(policy, Path(pretrained_name_or_path))
        return policy

    def reset(self) -> None:
        """Start of an episode: forget the `dt` context, the queue of past frames and the memo."""
        self._context = []
        self._frames = []
        self._memo = None
        self._memo_frame = None
        self._still = None

    def queued_frames(self, frame: Tensor) -> tuple[Tensor, ...]:
        """The last `n_obs_steps` frames `(B, 3, H, W)`, the current one last, unstacked
        (`patch_embedding.Image`), from a queue that `reset` clears.

        At an episode's start the first frame fills the queue, as lerobot's delta indices repeat an
        episode's first frame for steps before it in training.
        """
        n = self.config.n_obs_steps
        self._frames = ([*self._frames, frame] if self._frames else [frame] * n)[-n:]
        return tuple(self._frames)

    # ---- the dt context -----------------------------------------------------------------------
    def dt_training_inputs(self, batch: dict[str, Tensor]) -> tuple[Tensor, ...]:
        """`(frames, returns, actions, pad)` from a batch loaded with the config's delta indices.

        `batch[image]` is `(B, K, 3, H, W)`, `batch["action"]` `(B, K, 1)`, `batch["next.reward"]`
        `(B, K + horizon - 1, 1)`. The return-to-go of context step k is the sum of the rewards of
        steps k .. k + horizon - 1 that lie inside the episode.
        """
        cfg = self.config
        frames = batch[cfg.image_key]
        b, k = frames.shape[:2]
        pad = batch.get(f"{cfg.image_key}_is_pad", torch.zeros(b, k, dtype=torch.bool, device=frames.device))
        reward = batch[REWARD].reshape(b, -1).float()
        reward_pad = batch.get(f"{REWARD}_is_pad")
        if reward_pad is not None:
            reward = reward.masked_fill(reward_pad.bool(), 0.0)
        returns = reward.unfold(1, cfg.dt_return_horizon, 1).sum(-1) / cfg.dt_return_scale  # (B, K)
        actions = batch[ACTION].reshape(b, k)
        return frames, returns, actions, pad.bool()

    def dt_inference_inputs(self, frame: Tensor) -> tuple[Tensor, ...]:
        """Context from this episode's past steps plus the current frame `(B, 3, H, W)`; steps
        before the episode start are pad, every return-to-go is `target_return`."""
        k = self.config.dt_context
        past = self._context[-(k - 1) :] if k > 1 else []
        n_pad = k - 1 - len(past)
        b = frame.shape[0]
        frames = [frame] * n_pad + [f for f, _ in past] + [frame]
        blank = torch.zeros(b, dtype=torch.long, device=frame.device)
        # The current step's action is the one being predicted: a placeholder that the model drops.
        actions = [blank] * n_pad + [a for _, a in past] + [blank]
        pad = torch.zeros(b, k, dtype=torch.bool, device=frame.device)
        pad[:, :n_pad] = True
        returns = self.target_return.expand(b, k)
        return torch.stack(frames, 1), returns, self.withheld(torch.stack(actions, 1)), pad

    def model_inputs(self, batch: dict[str, Tensor]) -> tuple[Tensor, ...]:
        """The backbone's inputs from a training batch: the image, or dt's context tuple.

        With `n_obs_steps` > 1 the image arrives as `(B, T, 3, H, W)` and becomes `(B, T * 3, H, W)`.
        """
        if self.config.backbone == "dt":
            frames, returns, actions, pad = self.dt_training_inputs(batch)
            return frames, returns, self.withheld(actions), pad
        x = self.image_input(batch[self.config.image_key])
        return (random_shift(x, self.config.augment_shift),) if self.training else (x,)

    def withheld(self, actions: Tensor) -> Tensor:
        """`(B, K)` context actions with `dt_action_dropout`'s share set to -1 (withheld): each at
        random in training, all at 1.0 (in training and in play), none in play below 1."""
        p = self.config.dt_action_dropout
        if p >= 1.0:
            return torch.full_like(actions, -1)
        if p == 0.0 or not self.training:
            return actions
        return actions.masked_fill(torch.rand(actions.shape, device=actions.device) < p, -1)

    def image_input(self, image: Tensor) -> Tensor:
        """`(B, 3, H, W)` or `(B, T, 3, H, W)` -> the image backbones' `(B, T * 3, H, W)` input."""
        expected = IN_CHANNELS * self.config.n_obs_steps
        x = image.flatten(1, 2) if image.dim() == 5 else image
        if x.dim() != 4 or x.shape[1] != expected or tuple(x.shape[-2:]) != tuple(self.config.input_size):
            raise ValueError(self._shape_message(f"(B, {self.config.n_obs_steps}, ", image))
        return x

    def check_frame(self, frame: Tensor) -> None:
        """Refuse anything but one preprocessed frame `(B, 3, H, W)` per game, with how to build it
        (a raw env observation would otherwise die deep in the patch encoder)."""
        cfg = self.config
        if (
            frame.dim() != 4
            or frame.shape[1] != IN_CHANNELS
            or tuple(frame.shape[-2:]) != tuple(cfg.input_size)
        ):
            raise ValueError(self._shape_message("(B, ", frame))

    def _shape_message(self, lead: str, got: Tensor) -> str:
        cfg = self.config
        return (
            f"swinplus expects its preprocessor's output {lead}{IN_CHANNELS}, {cfg.input_size[0]}, "
            f"{cfg.input_size[1]}) float, got {tuple(got.shape)}; build the preprocessor with "
            "make_pre_post_processors(policy.config, pretrained_path=CKPT) and pass it the observation "
            "(lerobot.envs.utils.preprocess_observation for a raw env observation)"
        )

    def head_logits(self, batch: dict[str, Tensor]) -> list[Tensor]:
        """Logits of every head, `num_block_outputs` tensors of shape `(B, K)` (training batches)."""
        return self.model(*self.model_inputs(batch))

    def targets(self, batch: dict[str, Tensor]) -> Tensor:
        """`(B,)` int64 class labels. The action arrives as `(B, 1)`, or `(1, B)` (lerobot's processor
        gives a collated `(B,)` a batch axis), or with `dt`'s context of K steps as `(B, K)` or
        `(B, K, 1)`. The last step is the label; K is the number of action delta indices the config
        asks lerobot for (1 without any)."""
        action, n = batch[ACTION], batch[self.config.image_key].shape[0]
        k = len(self.config.action_delta_indices or [0])
        if action.numel() != n * k:
            raise ValueError(f"expected {k} action(s) per sample, got action shape {tuple(action.shape)}")
        return action.reshape(n, -1)[:, -1].long()

    def head_terms(
        self, inputs: tuple[Tensor, ...], target: Tensor, soft: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """The step's tensor work: per-head losses `(heads, B)` (the cross-entropy, mixed with the KL
        to `soft` `(B, K)` by `distill_mix`, `distillation.head_losses`) and the logged statistics
        `(2 * heads + 1,)` (each head's mean loss, each head's accuracy, the accuracy of their mean).

        No `.item()` in here: `forward` turns the statistics into floats with one host read.
        """
        logits = [lg.float() for lg in self.model(*inputs)]  # bf16 under autocast; the loss in fp32
        per_head = head_losses(logits, target, soft, self.config.distill_mix)
        hits = torch.stack([lg.detach().argmax(-1) == target for lg in logits]).float().mean(1)
        chosen = mean_logits([lg.detach() for lg in logits])
        acc = (chosen.argmax(-1) == target).float().mean()
        return per_head, torch.cat([per_head.detach().mean(1), hits, acc[None]])

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict[str, float]]:
        inputs = self.model_inputs(batch)
        target = self.targets(batch)
        if self.config.backbone == "dt" and self.training:
            # inputs[1] holds the returns-to-go (B, K); the current step's is the last.
            self.target_return.copy_(torch.maximum(self.target_return, inputs[1][:, -1].detach().max()))
        soft = None
        if self.config.distill_mix > 0:
            press_values = require_values(
                batch, self.config.distill_mix, len(target), self.config.num_classes
            )
            soft = value_targets(press_values.to(target.device), self.config.distill_temperature)
        per_head, stats = self.head_terms(inputs, target, soft)
        per_sample = (self.head_weights[:, None] * per_head).sum(0)  # (B,)
        n = len(per_head)
        values = stats.tolist()
        info: dict[str, float] = {f"loss_h{k}": values[k] for k in range(n)}
        info.update({f"acc_h{k}": values[n + k] for k in range(n)})
        info["acc"] = values[2 * n]
        if reduction == "none":
            return per_sample, info
        loss = per_sample.mean()
        info["loss_total"] = loss.item()
        return loss, info

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        """`(B, 1, 1)` int64: a chunk of one action."""
        return self.select_action(batch)[:, None]

    @torch.no_grad()
    def action_logits(self, batch: dict[str, Tensor]) -> Tensor:
        """`(B, K)` logits, the mean of the heads', for the current frame of a game.

        `batch[image]` is the current preprocessed frame `(B, 3, H, W)`. With `n_obs_steps` > 1 the
        frame joins the queue of past frames (cleared by `reset`); `dt` reads its episode context,
        which `select_action` extends. The image backbones run only the games whose input changed
        since the last call (`repeated_inputs`); the others get their last logits back.
        """
        frame = batch[self.config.image_key]
        self.check_frame(frame)
        forward = self._inference_forward()
        if self.config.backbone == "dt":
            return mean_logits(forward(*self.dt_inference_inputs(frame)))
        previous = self._frames[-1] if self._frames else self._memo_frame
        x = self.queued_frames(frame) if self.config.n_obs_steps > 1 else frame
        repeated = self.repeated_inputs(frame, previous)
        if repeated is None or not bool(repeated.any()):
            logits = mean_logits(forward(x))
        else:
            # Only the games whose input changed are run, as a smaller batch.
            logits = self._memo.clone()
            fresh = ~repeated
            if bool(fresh.any()):
                rows = x[fresh] if isinstance(x, Tensor) else tuple(f[fresh] for f in x)
                logits[fresh] = mean_logits(forward(rows))
        # Training mode (dropout) leaves no memo: its logits are not the network's fixed function.
        self._memo = None if self.training else logits
        self._memo_frame = frame if self.config.n_obs_steps == 1 else None
        return logits

    def repeated_inputs(self, frame: Tensor, previous: Tensor | None) -> Tensor | None:
        """`(B,)` bool: the games whose whole input (the last `n_obs_steps` frames) equals the one of
        the step before, whose logits the memo then holds; None when there is no usable memo.

        In evaluation the network is a fixed function of its input, and lerobot-eval keeps stepping
        every game of a batch until the longest ends, feeding a finished game its last observation
        (`FreezeAfterEpisodeEnd`); frozen boards repeat frames too. The input repeats when the
        newest frame has equalled the one before for `n_obs_steps` steps in a row; only that frame
        is compared (`torch.equal` per game stops at the first difference).
        """
        if self.training or previous is None or previous.shape != frame.shape:
            self._still = None
            return None
        same = torch.tensor([torch.equal(f, p) for f, p in zip(frame, previous, strict=True)])
        self._still = (self._still + 1) * same if self._still is not None else same.long()
        if self._memo is None or self._memo.shape[0] != frame.shape[0]:
            return None
        return (self._still >= self.config.n_obs_steps).to(frame.device)

    def _inference_forward(self) -> Any:
        """The model's forward, or its `torch.compile` where `compile_inference` asks for it (made at the
        first call, so that lerobot-eval imports the compiler only then)."""
        if not self.config.compile_inference:
            return self.model.forward
        if self._compiled_forward is None:
            # The inference batch shrinks with the memo: dynamic shapes are left to the compiler.
            self._compiled_forward = torch.compile(self.model.forward, mode=self.config.compile_mode)
        return self._compiled_forward

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        """`(B, 1)` int64 class indices: the argmax of `action_logits`, or with
        `action_selection="sample"` a draw from their softmax.

        `dt` adds the frame and the chosen action to its episode context (cleared by `reset`).
        """
        action = choose(self.action_logits(batch), self.config.action_selection)
        if self.config.backbone == "dt":
            frame = batch[self.config.image_key]
            self._context = [*self._context[-(self.config.dt_context - 1) :], (frame, action)]
        return action[:, None]
