"""Held-out accuracy split by what the expert is doing: travelling (no points in this decision and the
next `K - 1`, the frames `--policy.travel_weight` weighs) or scoring; and changing its press (a
keyframe: the press differs from the decision before, the frames `--policy.keyframe_weight` weighs)
or holding it. The mean head's argmax against the expert's press, on every `--every`-th frame of the
episodes lerobot-train holds out; each checkpoint reads the same frames through its own preprocessor.

    .venv/bin/python scripts/travel_accuracy.py runs/combo/data/round0 RUN/swinplus/seed*/train/checkpoints/last/pretrained_model

Prints one line per checkpoint: the accuracy on all frames; on the keyframes (and their share) and the
others, and on how many keyframes it chose the press of the decision before (copying it); then for
each K on the travelling frames (and their share) and on the others.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.policies.factory import make_pre_post_processors
from tqdm import tqdm

from lerobot_swinplus.jobs.table4.cells import frame_labels
from lerobot_swinplus.jobs.validation import heldout_episodes
from lerobot_swinplus.policy.modeling_swinplus import SwinPlusPolicy, combine_heads
from lerobot_swinplus.policy.training_extras import keyframes, travelling


def episode_travelling(rewards: np.ndarray, horizon: int) -> np.ndarray:
    """`(T,)` bool for one episode's rewards `(T,)`: `training_extras.travelling` on each decision's
    window of `horizon` rewards, those past the episode's end padded, as lerobot's delta indices pad."""
    ahead = np.arange(len(rewards))[:, None] + np.arange(horizon)[None]  # (T, H)
    window = rewards[np.minimum(ahead, len(rewards) - 1)]
    return travelling(torch.from_numpy(window), torch.from_numpy(ahead >= len(rewards))).numpy()


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("dataset_root", type=Path)
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--repo-id", default="local/mspacman")
    parser.add_argument("--eval-split", type=float, default=0.1, help="lerobot-train's --dataset.eval_split")
    parser.add_argument("--every", type=int, default=3, help="read every N-th held-out frame")
    parser.add_argument("--horizons", default="15,30", help="K values, comma-separated")
    args = parser.parse_args()
    horizons = [int(k) for k in args.horizons.split(",")]

    meta = LeRobotDatasetMetadata(args.repo_id, root=args.dataset_root)
    columns = pd.concat(frame_labels(args.dataset_root, ("next.reward", "action", "episode_index", "index")))
    rows: list[int] = []
    flags: dict[int, list[np.ndarray]] = {k: [] for k in horizons}
    before: list[np.ndarray] = []  # the press of the decision before (the first decision's own)
    labels: list[np.ndarray] = []
    episode, index, action, reward = (
        columns[c].to_numpy() for c in ("episode_index", "index", "action", "next.reward")
    )
    for ep in heldout_episodes(meta, args.eval_split):
        where = np.flatnonzero(episode == ep)
        keep = np.arange(0, len(where), args.every)
        rows.extend(index[where][keep].tolist())
        press = action[where]
        before.append(np.concatenate([press[:1], press[:-1]])[keep])
        labels.append(press[keep])
        for k in horizons:
            flags[k].append(episode_travelling(reward[where], k)[keep])
    travel = {k: np.concatenate(v) for k, v in flags.items()}
    previous, label = np.concatenate(before), np.concatenate(labels)
    # The rule `keyframe_weight` trains with; a first decision's press before is its own: no change.
    keyframe = keyframes(torch.from_numpy(np.stack([previous, label], 1)), None).numpy()

    policies = [SwinPlusPolicy.from_pretrained(ck).eval() for ck in args.checkpoints]
    pres = [
        make_pre_post_processors(p.config, pretrained_path=ck)[0]
        for p, ck in zip(policies, args.checkpoints, strict=True)
    ]
    dataset = LeRobotDataset(
        args.repo_id,
        root=args.dataset_root,
        # The frames' contexts; the labels come from the columns (a `keyframe_weight` checkpoint's
        # config would add the press before to the batch).
        delta_timestamps=resolve_delta_timestamps(replace(policies[0].config, keyframe_weight=1.0), meta),
    )
    presses: list[list[np.ndarray]] = [[] for _ in policies]
    with torch.no_grad():
        for lo in tqdm(range(0, len(rows), 64), desc="held-out frames", unit="batch"):
            raw = torch.utils.data.default_collate([dataset[i] for i in rows[lo : lo + 64]])
            for chosen_all, policy, pre in zip(presses, policies, pres, strict=True):
                batch = pre({key: v.clone() if torch.is_tensor(v) else v for key, v in raw.items()})
                chosen = combine_heads(policy.head_logits(batch), "mean").argmax(-1).cpu()
                chosen_all.append(chosen.numpy())
    for ck, chosen_all in zip(args.checkpoints, presses, strict=True):
        chosen = np.concatenate(chosen_all)
        c = chosen == label
        kept = chosen[keyframe] == previous[keyframe]
        line = f"{ck}: all {c.mean():.3f} ({len(c)} frames)"
        line += f" | keyframes {c[keyframe].mean():.3f} ({keyframe.mean():.0%} of frames)"
        line += f", others {c[~keyframe].mean():.3f}"
        line += f" (on {kept.mean():.0%} of the keyframes it keeps the press before)"
        for k in horizons:
            f = travel[k]
            line += f" | K={k}: travelling {c[f].mean():.3f} ({f.mean():.0%} of frames), others {c[~f].mean():.3f}"
        print(line)


if __name__ == "__main__":
    main()
