"""Held-out accuracy of every Action model head and of their mean, which `select_action` reads.

Uses lerobot-train's own split rule (`--dataset.eval_split`): the last ceil(n * split) episodes of
each task are held out. Run on a checkpoint:

    python -m lerobot_swinplus.jobs.validation CKPT/pretrained_model --dataset.root DIR --eval-split 0.1
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch
from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.feature_utils import get_delta_indices
from lerobot.policies.factory import make_pre_post_processors
from torch import Tensor
from tqdm import tqdm

from ..policy.modeling_swinplus import SwinPlusPolicy, mean_logits


def heldout_episodes(meta: LeRobotDatasetMetadata, eval_split: float) -> list[int]:
    """The episodes lerobot-train holds out for `eval_split` (see `make_train_eval_datasets`)."""
    by_task: dict[str, list[int]] = {}
    for ep, tasks in enumerate(meta.episodes["tasks"]):
        by_task.setdefault(tasks[0] if tasks else "", []).append(ep)
    held = []
    for eps in by_task.values():
        held.extend(eps[len(eps) - math.ceil(len(eps) * eval_split) :])
    return held


def episode_context_batches(
    dataset: LeRobotDataset,
    delta_indices: dict[str, list[int]],
    batch_size: int,
    plain_keys: tuple[str, ...] = ("action",),
) -> Iterator[dict[str, Any]]:
    """Batches with the same delta-index contexts `LeRobotDataset(delta_timestamps=...)` gives,
    built from each frame read once (lerobot's per-sample delta queries cost ~10 ms per index
    through `datasets`; for `dt` that is ~0.2 s a sample, see docs/performance.md).

    A key with deltas `d` at frame t of an episode [s, e) reads frames clamp(t + d, s, e - 1) and
    gets `<key>_is_pad` = (t + d < s) | (t + d >= e), exactly lerobot's rule; `plain_keys` without
    deltas (the action, when only the image has a context) come as they are. `dataset` must be
    loaded without delta timestamps.
    """
    plain = [k for k in plain_keys if k not in delta_indices]
    columns: dict[str, list[Tensor]] = {key: [] for key in [*delta_indices, *plain]}
    episode = []
    for i in tqdm(range(len(dataset)), desc="reading frames", unit="frame", leave=False):
        item = dataset[i]
        for key in columns:
            columns[key].append(item[key])
        episode.append(int(item["episode_index"]))
    n = len(episode)
    ep = torch.tensor(episode)
    # First and one-past-last position of each frame's episode (the dataset is in episode order).
    starts = torch.zeros(n, dtype=torch.long)
    ends = torch.zeros(n, dtype=torch.long)
    for e in ep.unique():
        where = (ep == e).nonzero().flatten()
        starts[where], ends[where] = int(where[0]), int(where[-1]) + 1
    for lo in range(0, n, batch_size):
        t = torch.arange(lo, min(lo + batch_size, n))
        batch: dict[str, Any] = {}
        for key, deltas in delta_indices.items():
            want = t[:, None] + torch.tensor(deltas)[None]  # (B, D)
            s, e = starts[t][:, None], ends[t][:, None]
            idx = torch.maximum(s, torch.minimum(e - 1, want))
            batch[key] = torch.stack([torch.stack([columns[key][j] for j in row]) for row in idx.tolist()])
            batch[f"{key}_is_pad"] = (want < s) | (want >= e)
        for key in plain:
            batch[key] = torch.stack([columns[key][j] for j in t.tolist()])
        for key in ("action", "next.reward"):  # lerobot squeezes these to (B, D) for 1-element features
            if key in batch and batch[key].dim() == 3 and batch[key].shape[-1] == 1:
                batch[key] = batch[key][..., 0]
        yield batch


@torch.no_grad()
def head_accuracies(
    checkpoint: Path, repo_id: str, root: Path, episodes: list[int], batch_size: int = 64
) -> dict[str, Any]:
    """Accuracy of each head and of the heads' mean (what `select_action` reads) on `episodes`."""
    policy = SwinPlusPolicy.from_pretrained(checkpoint).eval()
    pre, _ = make_pre_post_processors(policy.config, pretrained_path=str(checkpoint))
    # The same contexts as lerobot-train's delta timestamps (the `dt` backbone needs them).
    meta = LeRobotDatasetMetadata(repo_id, root=root)
    delta = resolve_delta_timestamps(policy.config, meta)
    dataset = LeRobotDataset(repo_id, root=root, episodes=episodes)
    if delta:
        loader = episode_context_batches(dataset, get_delta_indices(delta, meta.fps), batch_size)
    else:
        loader = torch.utils.data.DataLoader(dataset, batch_size=batch_size, shuffle=False, num_workers=0)
    n_heads = policy.config.num_block_outputs
    correct = torch.zeros(n_heads + 1)
    total = 0
    for batch in tqdm(loader, desc="held-out accuracy", unit="batch", leave=False):
        batch = pre(batch)
        target = policy.targets(batch).cpu()
        logits = policy.head_logits(batch)
        preds = [lg.argmax(-1) for lg in logits]
        preds.append(mean_logits(logits).argmax(-1))
        correct += torch.tensor([(p.cpu() == target).sum().item() for p in preds], dtype=torch.float)
        total += target.numel()
    acc = (correct / max(total, 1)).tolist()
    return {
        "frames": total,
        "episodes": episodes,
        "heads": {f"h{k}": acc[k] for k in range(n_heads)},
        "mean": acc[n_heads],
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m lerobot_swinplus.jobs.validation",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("checkpoint", type=Path, help="a pretrained_model folder")
    parser.add_argument("--dataset.root", dest="root", type=Path, required=True)
    parser.add_argument("--dataset.repo_id", dest="repo_id", default="local/mspacman")
    parser.add_argument("--eval-split", type=float, default=0.1)
    parser.add_argument("--output", type=Path, help="write the figures as JSON here")
    args = parser.parse_args(argv)
    if not (args.checkpoint / "config.json").is_file():
        parser.error(f"{args.checkpoint} is not a pretrained_model folder (no config.json)")
    if not (args.root / "meta" / "info.json").is_file():
        parser.error(f"--dataset.root {args.root} is not a LeRobot dataset (no meta/info.json)")
    if not 0.0 < args.eval_split <= 1.0:
        parser.error(f"--eval-split must be in (0, 1], got {args.eval_split}")
    meta = LeRobotDatasetMetadata(args.repo_id, root=args.root)
    result = head_accuracies(
        args.checkpoint, args.repo_id, args.root, heldout_episodes(meta, args.eval_split)
    )
    text = json.dumps(result, indent=2)
    print(text)
    if args.output:
        args.output.write_text(text)


if __name__ == "__main__":
    main()
