"""How fast a policy configuration learns, in memory, without lerobot-train's loader: held-out
accuracy after N steps for several configurations on the same frames (the figures behind the
LayerNorm table in docs/quality.md).

    .venv/bin/python scripts/probe_learning.py DATASET_ROOT '{"paper": {}, "no-norm": {"token_norm": "none"}}' \\
        --steps 800 --train-frames 4000

Each configuration is `SwinPlusConfig` keyword arguments plus `lr`, `batch_size`, and `"cnn": true` for
the Nature-DQN convolution stack (Mnih et al. 2015) behind the same Preprocessor, as a reference. The
last episode of the dataset is held out (its first 1,500 frames); the training frames are drawn at
random from the others. Inputs are preprocessed once with a background from the training frames.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from lerobot.datasets import LeRobotDataset
from torch import nn

from lerobot_swinplus.policy.configuration_swinplus import SwinPlusConfig
from lerobot_swinplus.policy.modeling_swinplus import SwinPlusPolicy, combine_heads
from lerobot_swinplus.policy.processor_swinplus import SwinPlusPreprocessorStep, compute_background


class NatureCNN(nn.Module):
    """The DQN convolution stack and a 256-unit layer: `(B, C, H, W)` -> a list of one `(B, K)` logits."""

    def __init__(self, channels: int, size: tuple[int, int], classes: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(channels, 32, 8, 4), nn.ReLU(), nn.Conv2d(32, 64, 4, 2), nn.ReLU(),
            nn.Conv2d(64, 64, 3, 1), nn.ReLU(), nn.Flatten(), nn.LazyLinear(256), nn.ReLU(), nn.Linear(256, classes),
        )  # fmt: skip
        self.net(torch.zeros(1, channels, *size))

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        return [self.net(x)]


def load(root: str, n_train: int) -> tuple[torch.Tensor, ...]:
    ds = LeRobotDataset("local/mspacman", root=root)
    episode = np.array([int(e) for e in ds.hf_dataset["episode_index"]])
    action = torch.tensor([int(torch.as_tensor(a).reshape(-1)[0]) for a in ds.hf_dataset["action"]])
    held = np.flatnonzero(episode == episode.max())[:1500]
    rest = np.flatnonzero(episode != episode.max())
    train = np.sort(np.random.default_rng(0).choice(rest, min(n_train, len(rest)), replace=False))

    def previous(idx: np.ndarray) -> np.ndarray:  # lerobot repeats an episode's first frame
        return np.array([i - 1 if i > 0 and episode[i - 1] == episode[i] else i for i in idx])

    step = SwinPlusPreprocessorStep()
    sample = train[:: max(1, len(train) // 512)]
    step.background, step.mean, step.std = compute_background(
        torch.stack([ds[int(i)]["observation.image"] for i in sample])
    )

    def pre(idx: np.ndarray) -> torch.Tensor:
        """Preprocessed `(N, 3, 252, 234)` frames, kept in bfloat16 (a float32 copy of 10,000
        frames would take 7 GB); the raw screens are read and dropped 256 at a time."""
        chunks = []
        for i in range(0, len(idx), 256):
            raw = torch.stack([ds[int(j)]["observation.image"] for j in idx[i : i + 256]])
            chunks.append(step.observation({"observation.image": raw})["observation.image"].bfloat16())
        return torch.cat(chunks)

    return (
        pre(train),
        pre(previous(train)),
        action[train],
        pre(held),
        pre(previous(held)),
        action[held],
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("root")
    p.add_argument("configs", help="JSON object: name -> configuration")
    p.add_argument("--steps", type=int, default=800)
    p.add_argument("--train-frames", type=int, default=4000)
    p.add_argument("--evals", type=int, default=4, help="held-out measurements per run")
    args = p.parse_args()
    x_tr, p_tr, y_tr, x_te, p_te, y_te = load(args.root, args.train_frames)
    majority = y_te.bincount().max().item() / len(y_te)
    print(f"{len(y_tr)} training frames, {len(y_te)} held-out frames (majority class {majority:.3f})")
    from lerobot.configs import FeatureType, PolicyFeature

    for name, spec in json.loads(args.configs).items():
        spec = dict(spec)
        lr, bs, cnn = spec.pop("lr", 3e-4), spec.pop("batch_size", 16), spec.pop("cnn", False)
        torch.manual_seed(0)
        cfg = SwinPlusConfig(
            device="cpu",
            action_names=["UP", "RIGHT", "LEFT", "DOWN"],
            input_features={"observation.image": PolicyFeature(FeatureType.VISUAL, (3, 210, 160))},
            output_features={"action": PolicyFeature(FeatureType.ACTION, (1,))},
            **spec,
        )
        policy = SwinPlusPolicy(cfg)
        if cnn:
            policy.model = NatureCNN(3 * cfg.n_obs_steps, cfg.input_size, cfg.num_classes)
            policy.head_weights = torch.ones(1)
        two = cfg.n_obs_steps == 2
        opt = torch.optim.AdamW(policy.parameters(), lr=lr, weight_decay=cfg.optimizer_weight_decay)
        gen, t0 = torch.Generator().manual_seed(0), time.perf_counter()
        for it in range(1, args.steps + 1):
            policy.train()
            b = torch.randint(len(y_tr), (bs,), generator=gen)
            x = (torch.stack([p_tr[b], x_tr[b]], 1) if two else x_tr[b]).float()
            loss, _ = policy.forward({"observation.image": x, "action": y_tr[b][:, None]})
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(policy.parameters(), cfg.optimizer_grad_clip_norm)
            opt.step()
            if it % max(1, args.steps // args.evals) == 0:
                policy.eval()
                correct = 0
                with torch.no_grad():
                    for i in range(0, len(y_te), 128):
                        x = (
                            torch.stack([p_te[i : i + 128], x_te[i : i + 128]], 1)
                            if two
                            else x_te[i : i + 128]
                        ).float()
                        logits = combine_heads(
                            policy.model(policy.image_input(x))
                            if not cnn
                            else policy.model(x.flatten(1, 2) if two else x),
                            "mean",
                        )
                        correct += (logits.argmax(-1) == y_te[i : i + 128]).sum().item()
                print(
                    f"{name}: step {it} held-out {correct / len(y_te):.3f} ({time.perf_counter() - t0:.0f} s)",
                    flush=True,
                )


if __name__ == "__main__":
    main()
