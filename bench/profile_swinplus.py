"""Where the time goes: torch.profiler tables of a swinplus training step and of select_action.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/profile_swinplus.py [--batch 16] [--rows 15]

Prints the operators by self CPU time for (1) `--steps` training steps (forward, Eq. 6 loss,
backward, AdamW) at batch `--batch`, all threads, and (2) 200 `select_action` calls at batch 1
through the preprocessor, one thread.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from bench_inference import pipeline
from bench_train import make_step, policy, policy_batch
from torch.profiler import ProfilerActivity, profile


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--rows", type=int, default=15)
    args = parser.parse_args()
    torch.manual_seed(0)
    p = policy("swinplus")
    batch = policy_batch(p, args.batch)
    step = make_step(p, lambda: p.forward(batch)[0])
    step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(args.steps):
            step()
    print(f"training, batch {args.batch}, {torch.get_num_threads()} threads, {args.steps} steps:\n")
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=args.rows))

    torch.set_num_threads(1)
    call = pipeline("swinplus")
    obs = {"pixels": np.random.default_rng(0).integers(0, 256, (1, 210, 160, 3), dtype=np.uint8)}
    for _ in range(30):
        call(obs)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(200):
            call(obs)
    print("\nselect_action + preprocessor, batch 1, 1 thread, 200 calls:\n")
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=args.rows))


if __name__ == "__main__":
    main()
