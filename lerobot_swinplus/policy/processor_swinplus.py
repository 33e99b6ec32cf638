"""The paper's Preprocessor (section 3.2) as lerobot processor steps.

Background Configurator: one background image per dataset, the per-pixel median of frames
sampled evenly across the dataset. Walls and other static objects are in (almost) every frame and
survive the median; Ms. Pac-Man, the ghosts and fruit move and are removed. So are the pellets that
are eaten in most frames, but not those eaten late (the median of the default job's data keeps the
top and bottom corridors'), so the same uneaten pellet is invisible in one corridor and shows in
another (the empty board instead, every pellet eaten, was measured and not adopted: docs/quality.md).

Dynamic Object Extractor (Eq. 1): `p = f_c(i - b)`: subtract the background, then resize to the
model input and normalise with per-channel statistics of the difference image. The difference is
kept signed: a pellet that is in the background but already eaten shows up as a negative value,
so no information about the board is thrown away.

The background and the statistics are the step's state: they are saved as safetensors beside the
checkpoint and restored by `from_pretrained`, so evaluation needs no dataset and sees exactly
the transform used in training.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor import (
    ObservationProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
)
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines
from torch import Tensor
from tqdm import tqdm

from . import distillation
from .configuration_swinplus import SwinPlusConfig

logger = logging.getLogger(__name__)


def compute_background(frames: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Background Configurator on sampled frames `(T, 3, H, W)` in [0, 1].

    Returns the background `(3, H, W)`, the per-pixel and per-channel median, and the per-channel
    mean and std `(3,)` of the difference images `frames - background`, used to normalise the model
    input.
    """
    background = frames.median(dim=0).values
    diff = frames - background
    mean = diff.mean(dim=(0, 2, 3))
    std = diff.std(dim=(0, 2, 3)).clamp_min(1e-3)
    return background, mean, std


def sample_dataset_frames(dataset_meta: Any, image_key: str, n_frames: int) -> Tensor:
    """`(T, 3, H, W)` float frames in [0, 1], sampled evenly over a LeRobot dataset's frames."""
    from lerobot.datasets import LeRobotDataset

    dataset = LeRobotDataset(dataset_meta.repo_id, root=dataset_meta.root)
    total = len(dataset)
    indices = np.unique(np.linspace(0, total - 1, min(n_frames, total)).round().astype(int))
    frames = []
    for i in tqdm(indices, desc="swinplus background", unit="frame", leave=False):
        img = dataset.hf_dataset[int(i)][image_key]  # (3, H, W) float in [0, 1] after lerobot's transform
        if not isinstance(img, Tensor):  # a PIL image when no transform is set
            img = torch.as_tensor(np.asarray(img)).permute(2, 0, 1).float() / 255.0
        frames.append(img)
    return torch.stack(frames)


def resize_bilinear(x: Tensor, size: tuple[int, int]) -> Tensor:
    """Bilinear resize (half-pixel centres, no antialias) of `(N, C, H, W)` float to `size`.

    On the CPU this goes through OpenCV, about 10x faster than `F.interpolate` at batch 1 (the
    lerobot-eval case; see docs/performance.md). Both sample the same points; they differ by the
    rounding of the interpolation weights (a test holds them within 1e-4 on [-0.5, 0.5] inputs,
    1.5e-5 seen); other devices use `F.interpolate`.
    """
    if x.device.type != "cpu" or x.requires_grad:
        return F.interpolate(x, size=size, mode="bilinear", align_corners=False)
    return _cv2_resize_channels_last(x.float().permute(0, 2, 3, 1), size)


def _cv2_resize_channels_last(x: Tensor, size: tuple[int, int]) -> Tensor:
    """OpenCV's bilinear resize of `(N, H, W, C)` float32 on the CPU -> `(N, C, *size)` in channels-last
    memory format: OpenCV's layout, viewed (copying it to contiguous took 13 of 19 ms at lerobot-eval's
    30 games, and the patch conv reads either layout; docs/performance.md)."""
    src = x.contiguous().numpy()
    dst = np.empty((src.shape[0], size[0], size[1], src.shape[3]), np.float32)

    def resize(i: int) -> None:
        # OpenCV drops a single channel axis on return, but writes in place whatever the channels.
        cv2.resize(src[i], (size[1], size[0]), dst=dst[i], interpolation=cv2.INTER_LINEAR)

    _over_frames(len(src), resize)
    return torch.from_numpy(dst).permute(0, 3, 1, 2)


def _over_frames(n: int, work: Callable[[int], None]) -> None:
    """`work(i)` for each of `n` frames, split over `torch.get_num_threads()` threads (NumPy and
    OpenCV release the GIL) where there are a few frames per thread. Threads rather than one
    whole-batch torch op: a strided permute of a training batch took 5 of the step's 17 ms, and
    OpenMP's threads, still spinning after a torch op, slowed OpenCV's resize beside them."""
    threads = min(torch.get_num_threads(), n // 4)
    if threads <= 1:
        for i in range(n):
            work(i)
        return

    def share(first: int) -> None:
        for i in range(first, n, threads):
            work(i)

    if threads not in _POOLS:
        _POOLS[threads] = ThreadPoolExecutor(threads, thread_name_prefix="swinplus-preprocess")
    list(_POOLS[threads].map(share, range(threads)))


_POOLS: dict[int, ThreadPoolExecutor] = {}


def dynamic_objects(
    frames: Tensor, background: Tensor, mean: Tensor, std: Tensor, size: tuple[int, int]
) -> Tensor:
    """Eq. 1 and the normalisation: `(resize(frames - background) - mean) / std`, `(N, 3, H, W)` ->
    `(N, 3, *size)`, with `background` `(3, H, W)` and the per-channel `mean`, `std` `(3,)`.

    The resize is linear and its weights sum to one, so the subtraction and the per-channel affine map
    are applied first, in one pass at the source size (fewer pixels than the model input), straight
    before OpenCV's resize: 1.2x faster than subtract -> resize -> normalise on
    a training batch (docs/performance.md), and equal to it within float rounding.
    """
    if frames.device.type != "cpu" or frames.requires_grad or frames.shape[-2:] == size:
        scale = std.reciprocal()
        offset = (background + mean[:, None, None]) * scale[:, None, None]  # (3, H, W)
        out = frames * scale[:, None, None] - offset
        return (
            out if out.shape[-2:] == size else F.interpolate(out, size, mode="bilinear", align_corners=False)
        )
    # The per-frame work in NumPy and OpenCV on our own threads, and no torch op just before them:
    # OpenMP's threads, spinning after one, slowed the resizes beside them 2x.
    src = frames.contiguous().numpy()  # (N, 3, H, W)
    planes_scale = 1.0 / std.numpy()[:, None, None]
    planes_offset = (background.numpy() + mean.numpy()[:, None, None]) * planes_scale
    dst = np.empty((src.shape[0], size[0], size[1], src.shape[1]), np.float32)

    def one(i: int) -> None:
        planes = src[i] * planes_scale
        planes -= planes_offset
        # The planes interleaved frame by frame, into the (H, W, 3) layout OpenCV reads.
        cv2.resize(cv2.merge(list(planes)), (size[1], size[0]), dst=dst[i], interpolation=cv2.INTER_LINEAR)

    _over_frames(len(src), one)
    return torch.from_numpy(dst).permute(0, 3, 1, 2)  # channels-last, as `_cv2_resize_channels_last`


@ProcessorStepRegistry.register(name="swinplus_preprocessor")
@dataclass
class SwinPlusPreprocessorStep(ObservationProcessorStep):
    """Background removal + resize + normalisation of one image key.

    Input `(B, 3, H, W)` float in [0, 1] (uint8 is accepted and scaled), output
    `(B, 3, input_size[0], input_size[1])` float32. A context of frames `(B, T, 3, H, W)` (the `dt`
    backbone's training batches) is transformed frame by frame.
    """

    image_key: str = "observation.image"
    input_size: tuple[int, int] = (252, 234)
    background: Tensor | None = field(default=None, repr=False)
    mean: Tensor | None = field(default=None, repr=False)
    std: Tensor | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.input_size = (int(self.input_size[0]), int(self.input_size[1]))

    def _state_on(self, ref: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        if self.background is None or self.mean is None or self.std is None:
            raise RuntimeError(
                "swinplus_preprocessor has no background: build the processors from a dataset "
                "(lerobot-train does) or load them from a checkpoint with from_pretrained"
            )
        if self.background.device != ref.device:
            # Cache on the input's device: the step runs after the device step.
            self.background, self.mean, self.std = (
                t.to(ref.device) for t in (self.background, self.mean, self.std)
            )
        return self.background, self.mean, self.std

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        img = observation[self.image_key]
        if img.dtype == torch.uint8:
            img = img.float() / 255.0
        background, mean, std = self._state_on(img)
        lead = img.shape[:-3]
        frames = img.float().reshape(-1, *img.shape[-3:])  # (N, 3, H, W)
        out = dynamic_objects(frames, background, mean, std, self.input_size)
        observation[self.image_key] = out.reshape(*lead, *out.shape[1:])
        return observation

    def get_config(self) -> dict[str, Any]:
        return {"image_key": self.image_key, "input_size": list(self.input_size)}

    def state_dict(self) -> dict[str, Tensor]:
        if self.background is None:
            return {}
        return {"background": self.background.cpu(), "mean": self.mean.cpu(), "std": self.std.cpu()}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        self.background, self.mean, self.std = state["background"], state["mean"], state["std"]

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        obs = features.get(PipelineFeatureType.OBSERVATION, {})
        if self.image_key in obs:
            ft = obs[self.image_key]
            obs[self.image_key] = PolicyFeature(type=ft.type, shape=(ft.shape[0], *self.input_size))
        return features


def make_swinplus_pre_post_processors(
    config: SwinPlusConfig,
    dataset_stats: dict[str, dict[str, Tensor]] | None = None,
    dataset_meta: Any | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Rename -> batch -> device -> normalise (identity) -> swinplus Preprocessor; and
    unnormalise (identity) -> cpu. The input pipeline keeps the expert's values in the batch
    (`distillation.to_transition`). The background comes from `dataset_meta` (lerobot-train sets
    `config._runtime_dataset_meta` in `make_policy`); without one, the step is left empty and
    must be filled by `load_state_dict` / `from_pretrained`.
    """
    dataset_meta = dataset_meta or getattr(config, "_runtime_dataset_meta", None)
    step = SwinPlusPreprocessorStep(image_key=config.image_key, input_size=config.input_size)
    if dataset_meta is not None:
        frames = sample_dataset_frames(dataset_meta, config.image_key, config.background_frames)
        step.background, step.mean, step.std = compute_background(frames)
        logger.info(
            f"swinplus background (median) computed from {len(frames)} frames of {dataset_meta.repo_id}"
        )
    s = make_default_policy_processor_steps(config, dataset_stats)
    pre, post = make_policy_processor_pipelines(
        input_steps=[s.rename_observations, s.add_batch_dim, s.to_device, s.normalize, step],
        output_steps=[s.unnormalize, s.to_cpu],
    )
    # The expert's values reach the loss (`distill_mix`) instead of being dropped as an unknown key.
    pre.to_transition = distillation.to_transition
    return pre, post
