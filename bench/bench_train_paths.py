"""The main job's `lerobot-train`, old path against new, whole runs side by side in one invocation.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_train_paths.py --dataset.root runs/main/data/round0 \
        [--steps 400] [--rounds 2] [--paths old,reads,new]

Every run is the main job's own command (`stages.train_command`: its recipe's policy flags, batch,
one loader worker, the training seed) on the same dataset for the same `--steps`; only the path
differs:

- `old`: the path before issue 22: lerobot 0.6.1's spawned loader workers (its default
  `--dataloader_multiprocessing_context=spawn`; a spawned worker imports no plugin) with lerobot's
  delta-timestamp reads, eager PyTorch, fp32;
- `fork` (not in the default `--paths`): forked loader workers (`commands.WORKER_CONTEXT`, what every
  job here asks for) with lerobot's reads (`SWINPLUS_COLUMN_READS=0`): the worker start alone;
- `reads`: forked workers with the plugin's one-column delta-timestamp reads
  (`lerobot_swinplus.data.column_reads`), eager, fp32;
- `new`: every fast path the jobs take: the column reads, the screen cache
  (`SWINPLUS_SCREEN_CACHE=1`, `lerobot_swinplus.data.cached_items`) and `recipes.fast_training_args("cpu")`
  (bf16 autocast where the CPU has bf16 hardware; the compiled step until it was retired, so the
  figures below the 2026-12-25 ones compiled);
- `new_w0` (not in the default `--paths`): the new path with `--num_workers=0`, the samples read in
  the main process between steps: whether the loader worker's decoding, running beside the step on
  the same 2 cores, is what lerobot's `updt_s` adds over the step alone (the same batches);
- `new_b64` (not in the default `--paths`): the new path at batch 64 for a quarter of the steps (the
  same samples): what a larger batch would buy, a recipe change that the main job has not adopted;
- `new_ddp8` (not in the default `--paths`): the new path in two data-parallel processes
  (`accelerate launch`, one thread each), batch 8 each: an effective batch of 16, the same steps, so
  every step's gradient is the mean over 16 samples as on one process (the same recipe);
- `new_ddp` (not in the default `--paths`): the same with batch 16 each for half the steps (an
  effective batch of 32, the same samples: a recipe change);
- `reads_pair`, `new_pair` (not in the default `--paths`): two independent runs of the `reads` or `new`
  path side by side, one thread each, training seeds 1000 and 1001, as `swinplus-pipeline --candidates
  2` trains its candidates; samples/s is the two runs' sum, `updt_s` and `data_s` their mean.

The paths run round-robin, `--rounds` times each, so drifting load hits them alike. samples/s is
measured between the first and the last logged step (lerobot's own timestamps), which leaves out
start-up and the compilation (paid in the first logged window, with a fresh compiler cache per run,
as on a new machine); `data_s` and `updt_s` are lerobot's own per-step figures, averaged over the
logged windows after the first; the wall time includes everything.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_lerobot_train import parse_steps

from lerobot_swinplus.data.cached_items import ENV_SWITCH as SCREEN_CACHE
from lerobot_swinplus.data.column_reads import ENV_SWITCH
from lerobot_swinplus.jobs.commands import WORKER_CONTEXT, stage_env, train_command
from lerobot_swinplus.jobs.recipes import SCALES, fast_training_args, has_fast_bf16, merge_policy_args

# lerobot 0.6.1's default, which the jobs here override (WORKER_CONTEXT).
SPAWN = "--dataloader_multiprocessing_context=spawn"
_FIGURE = re.compile(r"(updt_s|data_s):([0-9.]+)")


def start_path(path: str, root: Path, steps: int, log_freq: int, seed: int, tmp: Path) -> dict:
    """Start one lerobot-train run of `path` in the background; `collect` reads its figures."""
    recipe = SCALES["default"]
    base = path.removesuffix("_pair")
    # The new path with every fast option this machine has, whatever the run's length.
    extra = fast_training_args("cpu") if base.startswith("new") else ()
    processes = 2 if base.startswith("new_ddp") else 1
    batch = {"new_b64": 64, "new_ddp8": recipe.batch_size // 2}.get(base, recipe.batch_size)
    per_step = batch * processes  # samples per optimiser step
    steps, log_freq = steps * recipe.batch_size // per_step, max(1, log_freq * recipe.batch_size // per_step)
    # Data-parallel processes, and runs side by side, take one core each (intra-op threads scale poorly
    # at these shapes).
    env = stage_env(threads=1 if processes > 1 or path.endswith("_pair") else None)
    env[ENV_SWITCH] = "0" if base in ("old", "fork") else "1"
    env[SCREEN_CACHE] = "1" if base.startswith("new") else "0"
    # A fresh compiler cache per run: every compiled run pays a cold compilation, as on a new machine.
    env["TORCHINDUCTOR_CACHE_DIR"] = str(tmp / "inductor")
    cmd = train_command(
        root,
        tmp / "run",
        steps,
        batch,
        seed=seed,
        log_freq=log_freq,
        policy_args=merge_policy_args(recipe.policy_args, extra),
        processes=processes,
    )
    if base == "old":
        cmd = [SPAWN if arg in WORKER_CONTEXT else arg for arg in cmd]
    if base == "new_w0":
        cmd = ["--num_workers=0" if arg.startswith("--num_workers=") else arg for arg in cmd]
    log = tmp / "log.txt"
    with open(log, "w") as f:
        proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, text=True, env=env)
    return {"path": path, "proc": proc, "log": log, "per_step": per_step, "log_freq": log_freq}


def collect(run: dict) -> dict:
    """Wait for a run of `start_path`; its samples/s between the first and last logged step, and
    lerobot's mean `updt_s` / `data_s` over the logged windows after the first."""
    run["proc"].wait()
    log = run["log"].read_text()
    if run["proc"].returncode:
        raise SystemExit(f"{run['path']}: lerobot-train failed\n{log[-3000:]}")
    marks = parse_steps(log)
    (t_a, s_a), (t_b, s_b) = marks[0], marks[-1]
    windows = [
        dict(_FIGURE.findall(line)) for line in log.splitlines() if " step:" in line and "updt_s" in line
    ]
    later = windows[1:] or windows
    return {
        "sps": (s_b - s_a) * run["per_step"] / (t_b - t_a).total_seconds(),
        "updt_s": statistics.mean(float(w["updt_s"]) for w in later),
        "data_s": statistics.mean(float(w["data_s"]) for w in later),
        "first_window_s": (float(windows[0]["updt_s"]) + float(windows[0]["data_s"])) * run["log_freq"],
    }


def run_path(path: str, root: Path, steps: int, log_freq: int) -> dict:
    """One run of `path` (two side by side for a `_pair` path), its figures and wall time."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        seeds = (1000, 1001) if path.endswith("_pair") else (1000,)
        dirs = [Path(tmp) / str(seed) for seed in seeds]
        for d in dirs:
            d.mkdir()
        started = [start_path(path, root, steps, log_freq, s, d) for s, d in zip(seeds, dirs, strict=True)]
        runs = [collect(r) for r in started]
        wall = time.perf_counter() - t0
    return {
        "sps": sum(r["sps"] for r in runs),
        **{k: statistics.mean(r[k] for r in runs) for k in ("updt_s", "data_s", "first_window_s")},
        "wall": wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dataset.root", dest="root", type=Path, default=Path("runs/main/data/round0"))
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--paths", default="old,reads,new")
    args = parser.parse_args()
    root = args.root.resolve()
    paths = args.paths.split(",")
    log_freq = max(1, args.steps // 10)
    print(
        f"{os.cpu_count()} CPU cores; bf16 hardware: {has_fast_bf16('cpu')}; new path adds {fast_training_args()}"
    )
    print(
        f"main job recipe, batch {SCALES['default'].batch_size}, {args.steps} steps per run, {args.rounds} rounds\n"
    )
    runs: dict[str, list[dict]] = {p: [] for p in paths}
    for r in range(args.rounds):
        for p in paths:
            runs[p].append(run_path(p, root, args.steps, log_freq))
            x = runs[p][-1]
            print(
                f"round {r + 1} {p}: {x['sps']:.1f} samples/s, wall {x['wall']:.0f} s",
                file=sys.stderr,
                flush=True,
            )
    base = statistics.median(x["sps"] for x in runs[paths[0]])
    print("| path | samples/s (median) | vs old | updt_s | data_s | first logged window | wall per run |")
    print("|---|---|---|---|---|---|---|")
    for p in paths:
        rs = runs[p]
        med = statistics.median(x["sps"] for x in rs)
        print(
            f"| {p} | {med:.1f} | {med / base:.2f}x | {statistics.median(x['updt_s'] for x in rs):.3f} s "
            f"| {statistics.median(x['data_s'] for x in rs):.3f} s "
            f"| {statistics.median(x['first_window_s'] for x in rs):.0f} s "
            f"| {statistics.median(x['wall'] for x in rs):.0f} s |"
        )


if __name__ == "__main__":
    main()
