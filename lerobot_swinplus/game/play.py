"""A trained checkpoint playing from raw screens, through exactly the calls lerobot-eval makes.

`PolicyPlayer(CKPT)` loads a `pretrained_model/` folder (config, weights, processors) and maps each
`(210, 160, 3)` uint8 screen to a class index: lerobot's `preprocess_observation`, the checkpoint's
preprocessor pipeline, `select_action` (or a draw from the softmax of the same logits), the
postprocessor. It is what `agc-record --policy` (DAgger and the on-policy agreement) acts with, so
the states it visits are the states lerobot-eval's policy would visit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from lerobot.envs.utils import preprocess_observation
from lerobot.policies.factory import make_pre_post_processors

from ..policy.action_choice import choose
from ..policy.modeling_swinplus import SwinPlusPolicy


class PolicyPlayer:
    """Plays one game at a time with a swinplus checkpoint.

    Args:
        checkpoint: a `pretrained_model/` folder.
        sample: draw the class from the softmax instead of taking the argmax.
        seed: seeds the draws of `sample`.
        threads: torch threads (batch-1 inference gains nothing from more than one).
    """

    def __init__(self, checkpoint: str | Path, sample: bool = False, seed: int = 0, threads: int = 1) -> None:
        torch.set_num_threads(threads)
        self.checkpoint = str(checkpoint)
        self.policy = SwinPlusPolicy.from_pretrained(self.checkpoint).eval()
        self.pre, self.post = make_pre_post_processors(self.policy.config, pretrained_path=self.checkpoint)
        self.sample = sample
        self.generator = torch.Generator().manual_seed(seed)
        self.last_probs: np.ndarray | None = None

    @property
    def action_names(self) -> list[str]:
        return list(self.policy.config.action_names)

    def reset(self) -> None:
        """Start of an episode (the policy's frame queue or context is cleared)."""
        self.policy.reset()

    @torch.inference_mode()
    def __call__(self, screen: np.ndarray) -> int:
        """The class index to press for `screen` `(210, 160, 3)` uint8; `last_probs` keeps the softmax."""
        batch = self.pre(preprocess_observation({"pixels": np.ascontiguousarray(screen)[None]}))
        if self.policy.config.backbone == "dt":
            action = self.policy.select_action(batch)  # dt extends its context with the press
            self.last_probs = None
        else:
            logits = self.policy.action_logits(batch)
            probs = logits.softmax(-1)
            self.last_probs = probs[0].numpy()
            if self.sample:
                action = torch.multinomial(probs, 1, generator=self.generator)
            else:
                action = choose(logits, self.policy.config.action_selection)[:, None]  # as select_action
        return int(self.post(action).reshape(-1)[0])
