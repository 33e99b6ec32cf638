"""Does training wait on data? LeRobot's DataLoader against the training step, in one run.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_loader.py --dataset.root runs/main/data/round0

The loader is built as `lerobot-train` builds it: `LeRobotDataset` with the policy's delta
timestamps (`dt` loads 4 frames, 4 actions and 35 rewards per sample), shuffled, batch 16, for
several `num_workers`. The training step is the policy's forward + backward + AdamW on the same
batch size, with the Preprocessor applied (lerobot-train runs it in the main process after the
loader). Goal (issue 6): loader samples/s >= 2x training samples/s.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
import torch
from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.policies.factory import make_policy, make_pre_post_processors

from lerobot_swinplus import SwinPlusConfig


def loader_rate(dataset: LeRobotDataset, batch: int, workers: int, batches: int) -> float:
    loader = torch.utils.data.DataLoader(
        dataset,
        batch_size=batch,
        shuffle=True,
        num_workers=workers,
        drop_last=True,
        persistent_workers=False,
        prefetch_factor=2 if workers else None,
    )
    it = iter(loader)
    next(it)  # worker start-up is paid once per training run, not per batch
    t = time.perf_counter()
    for _ in range(batches):
        next(it)
    return batches * batch / (time.perf_counter() - t)


def train_rate(
    cfg: SwinPlusConfig, meta: LeRobotDatasetMetadata, dataset: LeRobotDataset, batch: int, steps: int
) -> float:
    policy = make_policy(cfg, ds_meta=meta).train()
    pre, _ = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    opt = torch.optim.AdamW(policy.parameters(), lr=3e-4)
    raw = next(iter(torch.utils.data.DataLoader(dataset, batch_size=batch, shuffle=True)))
    times = []
    for i in range(steps + 2):
        t = time.perf_counter()
        loss, _ = policy.forward(pre(dict(raw)))
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)
        if i >= 2:
            times.append(time.perf_counter() - t)
    return batch / float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dataset.root", dest="root", type=Path, default=Path("runs/main/data/round0"))
    parser.add_argument("--dataset.repo_id", dest="repo_id", default="local/mspacman")
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--workers", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--batches", type=int, default=40)
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--backbones", nargs="+", default=["swinplus", "dt"])
    args = parser.parse_args()
    meta = LeRobotDatasetMetadata(args.repo_id, root=args.root)
    print(f"machine: {platform.machine()}, torch {torch.__version__}; dataset {meta.total_frames} frames")
    print()
    print("| backbone | loader workers | loader samples/s | training samples/s | loader / training |")
    print("|---|---|---|---|---|")
    for backbone in args.backbones:
        cfg = SwinPlusConfig(device="cpu", backbone=backbone)
        cfg.set_dataset_feature_metadata(meta.features)
        dataset = LeRobotDataset(
            args.repo_id, root=args.root, delta_timestamps=resolve_delta_timestamps(cfg, meta)
        )
        train = train_rate(cfg, meta, dataset, args.batch_size, args.steps)
        for w in args.workers:
            rate = loader_rate(dataset, args.batch_size, w, args.batches)
            print(f"| {backbone} | {w} | {rate:.0f} | {train:.1f} | {rate / train:.1f}x |")


if __name__ == "__main__":
    main()
