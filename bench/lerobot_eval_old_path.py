"""`lerobot-eval` on the inference path as it was before the channels-last Preprocessor output, the
unstacked frames and the explicit CPU attention.

    .venv/bin/python bench/lerobot_eval_old_path.py <lerobot-eval arguments>

For `bench_eval_paths.py` only: the Preprocessor copies its output to contiguous, the queued frames
are stacked into one `(B, T * 3, H, W)` image, and the window attention takes SDPA without autograd
too. With `BENCH_EVAL_PATH=aten_softmax` only the explicit attention's `window_softmax` goes back to aten's
softmax (the path of commit 65a2a3c). Everything else is lerobot-eval's.
"""

from __future__ import annotations

import os

import torch
from lerobot.scripts.lerobot_eval import main

from lerobot_swinplus.policy import backbone_swinplus, processor_swinplus
from lerobot_swinplus.policy.modeling_swinplus import SwinPlusPolicy

queued_frames = SwinPlusPolicy.queued_frames
resize = processor_swinplus._cv2_resize_channels_last


def stacked_frames(self: SwinPlusPolicy, frame: torch.Tensor) -> torch.Tensor:
    """`(B, T * 3, H, W)`: the queue stacked along the channels."""
    return torch.stack(queued_frames(self, frame), 1).flatten(1, 2)


if __name__ == "__main__":
    if os.environ.get("BENCH_EVAL_PATH", "old") == "aten_softmax":
        backbone_swinplus.window_softmax = lambda scores: scores.softmax(dim=-1)
    else:
        SwinPlusPolicy.queued_frames = stacked_frames
        processor_swinplus._cv2_resize_channels_last = lambda x, size: resize(x, size).contiguous()
        backbone_swinplus.sdpa_pays = lambda x: True
    main()
