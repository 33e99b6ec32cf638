"""Whole `lerobot-train` runs: 1 process against 2 data-parallel processes, and the paper's epoch.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_lerobot_train.py --dataset.root runs/main/data/round0 \
        [--steps 80] [--paper-epoch]

- `1 process`: `lerobot-train --policy.type=swinplus`, batch 16, all cores.
- `2 processes`: `accelerate launch --multi_gpu --num_processes 2 ... lerobot-train` (LeRobot's
  data-parallel path, gloo on CPU), batch 16 per process (an effective batch of 32), one thread
  each.
- `--paper-epoch`: one epoch of the paper's 9,216 frames (576 steps of batch 16) in one process,
  and the projection to the paper's 100 epochs.

Samples/s are measured between the first and the last logged training step, so that start-up
(imports, the background image, worker start) is left out; it is reported on its own.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

from lerobot_swinplus.jobs.commands import accelerate_launch

BIN = Path(sys.executable).parent
STEP = re.compile(r"INFO (\d{4}-\d\d-\d\d \d\d:\d\d:\d\d) .*? step:(\d+[KM]?) ")


def parse_steps(log: str) -> list[tuple[datetime, int]]:
    out = []
    for stamp, step in STEP.findall(log):
        n = float(step[:-1]) * {"K": 1e3, "M": 1e6}[step[-1]] if step[-1] in "KM" else float(step)
        out.append((datetime.strptime(stamp, "%Y-%m-%d %H:%M:%S"), int(n)))
    return out


def train(args: argparse.Namespace, steps: int, processes: int, log_freq: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            str(BIN / "lerobot-train"),
            "--policy.type=swinplus",
            "--dataset.repo_id=local/mspacman",
            f"--dataset.root={args.root}",
            "--policy.device=cpu",
            f"--output_dir={Path(tmp) / 'run'}",
            f"--steps={steps}",
            "--batch_size=16",
            "--num_workers=1",
            f"--log_freq={log_freq}",
            f"--save_freq={steps}",
        ]
        env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
        if processes > 1:
            cmd = accelerate_launch(processes) + cmd
            env["OMP_NUM_THREADS"] = str(max(1, (os.cpu_count() or 2) // processes))
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
    log = proc.stdout + proc.stderr
    if proc.returncode:
        raise SystemExit(log[-3000:])
    marks = parse_steps(log)
    (t_a, s_a), (t_b, s_b) = marks[0], marks[-1]
    seconds = (t_b - t_a).total_seconds()
    samples = (s_b - s_a) * 16 * processes
    return {"wall": wall, "loop_s": seconds, "steps": s_b - s_a, "sps": samples / seconds}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dataset.root", dest="root", type=Path, default=Path("runs/main/data/round0"))
    parser.add_argument("--steps", type=int, default=80)
    parser.add_argument("--paper-epoch", action="store_true")
    args = parser.parse_args()
    args.root = args.root.resolve()
    print(f"{os.cpu_count()} CPU cores\n")
    print("| run | timed steps | samples/s | wall incl. start-up |")
    print("|---|---|---|---|")
    rows = {}
    for processes in (1, 2):
        r = train(args, args.steps, processes, log_freq=10)
        rows[processes] = r
        name = "1 process" if processes == 1 else f"{processes} processes (accelerate, effective batch 32)"
        print(f"| {name} | {r['steps']} | {r['sps']:.1f} | {r['wall']:.0f} s |")
    print(f"\n2-process / 1-process samples/s: {rows[2]['sps'] / rows[1]['sps']:.2f}x")
    if args.paper_epoch:
        r = train(args, 576, 1, log_freq=24)
        epoch_s = r["loop_s"] / r["steps"] * 576
        print(
            f"\npaper epoch (9,216 frames = 576 steps of 16): {epoch_s / 60:.1f} min in the training loop "
            f"({r['sps']:.1f} samples/s), {r['wall'] / 60:.1f} min wall with start-up; "
            f"100 epochs: {100 * epoch_s / 3600:.1f} h"
        )


if __name__ == "__main__":
    main()
