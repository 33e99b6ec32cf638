"""The default job's train stage against its own step alone, in one run on one host.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_train_stage.py --dataset.root runs/main/data/round0 \
        [--steps 2300] [--fast amp]

1. **The stage**: the job's own `lerobot-train` command (`commands.train_command`, the default
   recipe's flags, the fast path `--fast` names, one forked loader worker, the job's stage
   environment: the screen cache on) for `--steps` steps, timed as the job times it (the whole
   process: start-up, the background image, loading and training).
2. **The step alone**, on that stage's checkpoint through lerobot's public API, as in the probe the
   issue quotes: the checkpoint's preprocessor on a raw batch of synthetic frames of the dataset's
   shape, then forward (bf16 autocast where the checkpoint trained with `use_amp`), backward,
   clipping, AdamW; 2 threads; the median of 20 steps after 3 warm-up steps.

It prints the stage's samples/s ((steps x batch) / train_s) against the step's, the steady `updt_s`
and `data_s` lerobot logged (the median of the logged windows after the first), and `data_s`'s
share of a step. lerobot's `data_s` holds more than the loader: the uint8-to-float conversion and
the policy's preprocessor, both in the main process (the step alone above runs the preprocessor
too). So the stage runs through `timed_lerobot_train.py`, which times the wait in
`next(dataloader)` alone: the "loader wait" column, the mean over the steps after the first window.
Goals (issue 57): the stage at >= 0.9x the step; `data_s` <= 5 % of a step.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch
from bench_loader import cpu_name
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

from lerobot_swinplus.jobs.commands import checkpoint_of, stage_env, train_command
from lerobot_swinplus.jobs.recipes import SCALES, merge_policy_args

FAST = {
    "none": (),
    "amp": ("--policy.use_amp=true",),
}
LOGGED = re.compile(r"updt_s:([\d.]+) data_s:([\d.]+)")


def stage(
    root: Path, steps: int, fast: str, out: Path
) -> tuple[float, list[tuple[float, float]], list[float]]:
    recipe = SCALES["default"]
    cmd = train_command(
        root,
        out / "train",
        steps,
        recipe.batch_size,
        1000,
        max(1, steps // 25),
        merge_policy_args(FAST[fast], recipe.policy_args),
        max_pool_frames=recipe.max_pool_frames,
    )
    waits = out / "waits.json"
    timed = [sys.executable, str(Path(__file__).with_name("timed_lerobot_train.py")), str(waits), *cmd[1:]]
    t = time.perf_counter()
    proc = subprocess.run(timed, env=stage_env(), capture_output=True, text=True)
    train_s = time.perf_counter() - t
    if proc.returncode:
        sys.exit(f"lerobot-train failed:\n{(proc.stdout + proc.stderr)[-3000:]}")
    logged = [(float(u), float(d)) for u, d in LOGGED.findall(proc.stdout + proc.stderr)]
    return train_s, logged, json.loads(waits.read_text())


def step_alone(ckpt: Path, batch: int, steps: int = 20) -> float:
    torch.set_num_threads(2)
    torch.manual_seed(0)
    policy = get_policy_class("swinplus").from_pretrained(ckpt).train()
    pre, _ = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    shape = policy.config.input_features["observation.image"].shape
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-4)

    def one() -> float:
        raw = {
            "observation.image": torch.rand(batch, policy.config.n_obs_steps, *shape),
            "action": torch.randint(0, len(policy.config.action_names), (batch,)),
            "task": [""] * batch,
        }
        t = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bool(policy.config.use_amp)):
            loss, _ = policy.forward(pre(raw))
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 10.0)
        opt.step()
        opt.zero_grad(set_to_none=True)
        return time.perf_counter() - t

    for _ in range(3):
        one()
    return batch / statistics.median(one() for _ in range(steps))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dataset.root", dest="root", type=Path, default=Path("runs/main/data/round0"))
    parser.add_argument("--steps", type=int, default=2300)
    parser.add_argument("--fast", choices=list(FAST), default="amp")
    args = parser.parse_args()
    batch = SCALES["default"].batch_size
    print(
        f"machine: {cpu_name()}; torch {torch.__version__}; {args.steps} steps of {batch}, "
        f"fast path {args.fast}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        train_s, logged, waits = stage(args.root.resolve(), args.steps, args.fast, Path(tmp))
        step = step_alone(checkpoint_of(Path(tmp) / "train"), batch)
    stage_rate = args.steps * batch / train_s
    steady = logged[1:] or logged  # the first window holds the start-up (and any compilation)
    updt = statistics.median(u for u, _ in steady)
    data = statistics.median(d for _, d in steady)
    wait = statistics.mean(waits[len(waits) // 25 :])  # after the first logged window, as above
    print()
    print(
        "| train_s | stage samples/s | step alone samples/s | stage / step | updt_s | data_s | data_s share "
        "| loader wait | wait share |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    print(
        f"| {train_s:.1f} | {stage_rate:.1f} | {step:.1f} | {stage_rate / step:.2f}x | {updt:.3f} | "
        f"{data:.3f} | {data / (updt + data):.1%} | {wait:.4f} | {wait / (updt + data):.1%} |"
    )


if __name__ == "__main__":
    main()
