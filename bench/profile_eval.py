"""Where a `lerobot-eval` run of the plugin spends its time, stage by stage, and which tensor ops the
policy's forward spends it in.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/profile_eval.py \
        --policy.path runs/main/train/round0/checkpoints/last/pretrained_model [--episodes 30] [--ops-steps 100]

It runs the main job's lerobot-eval command (`commands.eval_command`: 30 games at once on seeds
1000-1029, one env process, full games), in this process (`lerobot.scripts.lerobot_eval.main`), with
timers around the pieces its
rollout loop calls: the env's step and reset, lerobot's `preprocess_observation`, each processor
pipeline by name, `select_action` (and inside it the network's forward), the env's `render` for the
videos, `env.call`, and `write_video` (which lerobot runs in threads after each batch). Totals are
wall seconds; "per step" divides by the rollout's steps (one step = one decision for every game of
the batch). With `--ops-steps N`, `torch.profiler` records steps 50 .. 50 + N (from one
`select_action` to the next: the Preprocessor is inside, the env is not torch) and prints the ops
by self CPU time; those steps are left out of the stage table, which they would inflate.

The timers themselves cost a few microseconds a call.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from lerobot.processor import pipeline
from lerobot.scripts import lerobot_eval

from lerobot_swinplus.game.atari_env import AtariEnv
from lerobot_swinplus.jobs.commands import eval_command
from lerobot_swinplus.policy.backbone_swinplus import SwinPlusBackbone
from lerobot_swinplus.policy.modeling_swinplus import SwinPlusPolicy

TOTALS: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)
# True while torch.profiler records: those steps are left out of the totals (the profiler slows them).
PROFILING = {"on": False}
FIRST_PROFILED = 50  # all 30 games are still alive there


def timed(name: str | Callable[..., str], fn: Callable[..., Any]) -> Callable[..., Any]:
    """`fn` with its wall time added to `TOTALS[name]`; `name` may be a function of the call's self."""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        key = name(args[0]) if callable(name) else name
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            if not PROFILING["on"]:
                TOTALS[key] += time.perf_counter() - t0
                CALLS[key] += 1

    return wrapper


def install_timers(ops_steps: int) -> None:
    gym.vector.SyncVectorEnv.step = timed(
        "env.step (the ALE games, lerobot's wrappers)", gym.vector.SyncVectorEnv.step
    )
    gym.vector.SyncVectorEnv.reset = timed("env.reset", gym.vector.SyncVectorEnv.reset)
    gym.vector.SyncVectorEnv.call = timed("env.call (task_description, ...)", gym.vector.SyncVectorEnv.call)
    AtariEnv.render = timed("env.render (frames for the videos)", AtariEnv.render)
    lerobot_eval.preprocess_observation = timed(
        "preprocess_observation (numpy -> torch)", lerobot_eval.preprocess_observation
    )
    lerobot_eval.write_video = timed("write_video (in threads, after each batch)", lerobot_eval.write_video)
    call = pipeline.DataProcessorPipeline.__call__
    pipeline.DataProcessorPipeline.__call__ = timed(lambda self: f"pipeline {self.name}", call)
    SwinPlusBackbone.forward = timed("  of which the network's forward", SwinPlusBackbone.forward)

    select = SwinPlusPolicy.select_action
    first, last = FIRST_PROFILED, FIRST_PROFILED + ops_steps
    prof = torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU])
    steps = {"n": 0}

    def select_action(self: SwinPlusPolicy, batch: dict, **kwargs: Any) -> torch.Tensor:
        step = steps["n"] = steps["n"] + 1
        PROFILING["on"] = bool(ops_steps) and first <= step <= last
        if ops_steps and step == first:
            prof.start()
        out = select(self, batch, **kwargs)
        if ops_steps and step == last:
            prof.stop()
            table = prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=25)
            print(f"\ntorch.profiler, select_action of steps {first}-{last} (totals over {ops_steps}):")
            print(table)
        return out

    SwinPlusPolicy.select_action = timed("select_action", select_action)


def report(wall: float) -> None:
    steps = CALLS["select_action"] or 1
    print(
        f"\nlerobot-eval wall {wall:.1f} s; the table counts the {steps} rollout steps torch.profiler did not record\n"
    )
    print("| piece | total s | calls | ms per step |")
    print("|---|---|---|---|")
    for key, total in sorted(TOTALS.items(), key=lambda kv: -kv[1]):
        print(f"| {key} | {total:.1f} | {CALLS[key]} | {1000 * total / steps:.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy.path", dest="ckpt", required=True)
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--ops-steps", type=int, default=0, help="steps whose ops torch.profiler records")
    args = ap.parse_args()
    install_timers(args.ops_steps)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = eval_command(args.ckpt, tmp, args.episodes, 1000, batch_size=args.episodes)
        sys.argv = cmd
        t0 = time.perf_counter()
        lerobot_eval.main()
        wall = time.perf_counter() - t0
        info = json.loads((Path(tmp) / "eval_info.json").read_text())["overall"]
    print(
        f"\n{args.episodes} games at once on seeds 1000-{999 + args.episodes}: `eval_s` {info['eval_s']:.1f} s, "
        f"mean score {info['avg_sum_reward']:.1f}"
    )
    report(wall)


if __name__ == "__main__":
    main()
