"""The loader alone: samples/s per worker core, lerobot's PNG decoding against the screen cache.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_loader.py --dataset.root runs/main/data/round0

The loader is built as `lerobot-train` builds it: `LeRobotDataset` with the policy's delta timestamps
(swinplus: two stacked frames; dt: 4 frames, 4 actions and 35 rewards), `return_uint8=True` as
lerobot-train's `make_dataset` opens it, shuffled, batch 16, forked workers. The main process only
takes the batches, so with one worker the figure is that worker core's rate. Paths:

- `pngs`: lerobot's reader with the plugin's one-column reads (`data.column_reads`), each sample
  decoding its PNGs;
- `cache`: `SWINPLUS_SCREEN_CACHE=1` (`data.cached_items`), the screens from the memory-mapped
  cache (built first if missing; its build time and size are printed).

Goal (issue 57): >= 2,000 samples/s per worker core with two stacked frames.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import time
from pathlib import Path

import torch
from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.datasets.factory import resolve_delta_timestamps

from lerobot_swinplus import SwinPlusConfig
from lerobot_swinplus.data import cached_items, screen_cache


def loader_rate(dataset: LeRobotDataset, batch: int, workers: int, batches: int) -> float:
    loader = torch.utils.data.DataLoader(
        dataset,
        batch_size=batch,
        shuffle=True,
        num_workers=workers,
        drop_last=True,
        multiprocessing_context="fork" if workers else None,
        prefetch_factor=2 if workers else None,
    )
    it = iter(loader)
    next(it)  # worker start-up is paid once per training run, not per batch
    t = time.perf_counter()
    for _ in range(batches):
        next(it)
    return batches * batch / (time.perf_counter() - t)


def cpu_name() -> str:
    out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    fields = dict(line.split(":", 1) for line in out.splitlines() if ":" in line)
    flags = fields.get("Flags", "")
    isa = "AMX" if "amx_bf16" in flags else "AVX-512 BF16" if "avx512_bf16" in flags else "AVX2"
    return f"{fields.get('Model name', platform.machine()).strip()}, {os.cpu_count()} cores, {isa}"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dataset.root", dest="root", type=Path, default=Path("runs/main/data/round0"))
    parser.add_argument("--dataset.repo_id", dest="repo_id", default="local/mspacman")
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--workers", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--batches", type=int, default=60)
    parser.add_argument("--backbones", nargs="+", default=["swinplus", "dt"])
    args = parser.parse_args()
    meta = LeRobotDatasetMetadata(args.repo_id, root=args.root)
    print(f"machine: {cpu_name()}; torch {torch.__version__}; dataset {meta.total_frames} frames")
    t = time.perf_counter()
    built = screen_cache.open_cache(args.root, screen_cache.image_keys(args.root)) is None
    screen_cache.ensure(args.root, screen_cache.image_keys(args.root))
    size = sum(p.stat().st_size for p in screen_cache.cache_dir(args.root).iterdir())
    how = f"built in {time.perf_counter() - t:.0f} s" if built else "found"
    print(
        f"screen cache: {how}, {size / 1e9:.2f} GB on disk ({size / meta.total_frames / 1e3:.1f} KB a screen)"
    )
    print()
    print("| backbone | path | loader workers | samples/s |")
    print("|---|---|---|---|")
    for backbone in args.backbones:
        # The default job's two stacked frames for the image backbones; dt reads its own context.
        frames = {} if backbone == "dt" else {"n_obs_steps": 2}
        cfg = SwinPlusConfig(device="cpu", backbone=backbone, **frames)
        cfg.set_dataset_feature_metadata(meta.features)
        delta = resolve_delta_timestamps(cfg, meta)
        for path in ("pngs", "cache"):
            os.environ[cached_items.ENV_SWITCH] = "1" if path == "cache" else "0"
            dataset = LeRobotDataset(args.repo_id, root=args.root, delta_timestamps=delta, return_uint8=True)
            for w in args.workers:
                batches = args.batches if path == "cache" or backbone != "dt" else max(2, args.batches // 10)
                rate = loader_rate(dataset, args.batch_size, w, batches)
                print(f"| {backbone} | {path} | {w} | {rate:,.0f} |")


if __name__ == "__main__":
    main()
