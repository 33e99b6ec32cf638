"""The main job's `lerobot-eval`, old inference path against new, whole runs side by side.

    HF_HUB_OFFLINE=1 .venv/bin/python bench/bench_eval_paths.py \
        --policy.path runs/main/train/round0/checkpoints/last/pretrained_model [--rounds 1] [--episodes 30] \
        [--paths old,aten_softmax,new]

Every run is the main job's own command (`commands.eval_command`: 30 games at once on seeds
1000-1029, one env process, full games) with both cores, as the evaluate stage runs it when the
baseline table serves the random agent and the expert. Only the inference path differs:

- `old`: the Preprocessor's output copied to contiguous, the two frames stacked into one
  `(B, 6, H, W)` image each step, SDPA window attention (`bench/lerobot_eval_old_path.py`);
- `aten_softmax`: `new` with aten's softmax in the explicit attention instead of `window_softmax`
  (the path of commit 65a2a3c);
- `new`: the plugin as it is: the Preprocessor's output left channels-last, the frames unstacked
  into the patch encoder, explicit window attention with `window_softmax` without autograd on the CPU.

The paths alternate, `--rounds` times each. ms per decision is lerobot-eval's own `eval_s` over the
decisions of all games (from the env's episode logs); the wall time includes start-up. The scores
of both paths are compared game by game.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lerobot_swinplus.jobs.commands import eval_command, eval_scores, stage_env

OLD_PATH = Path(__file__).resolve().parent / "lerobot_eval_old_path.py"


def run_path(path: str, ckpt: Path, episodes: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out, logs = Path(tmp) / "eval", Path(tmp) / "episodes"
        cmd = eval_command(ckpt, out, episodes, 1000, batch_size=30, episode_log_dir=logs)
        env = stage_env()
        if path != "new":
            cmd = [sys.executable, str(OLD_PATH), *cmd[1:]]
            env["BENCH_EVAL_PATH"] = path
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
        if proc.returncode:
            raise SystemExit(f"{path}: lerobot-eval failed\n{(proc.stdout + proc.stderr)[-3000:]}")
        info = json.loads((out / "eval_info.json").read_text())
        lengths = [len(np.load(f)["actions"]) for f in sorted(logs.glob("*.npz"))]
        return {
            "wall": wall,
            "eval_s": float(info["overall"]["eval_s"]),
            "decisions": sum(lengths),
            "longest": max(lengths),
            "scores": eval_scores(out),
        }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--policy.path", dest="ckpt", type=Path, required=True)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--paths", default="old,new", help="comma-separated; `old` first")
    args = parser.parse_args()
    ckpt = args.ckpt.resolve()
    paths = tuple(args.paths.split(","))
    if paths[0] != "old" or "new" not in paths or not set(paths) <= {"old", "aten_softmax", "new"}:
        raise SystemExit(
            f"--paths must start with old, include new, and name only old, aten_softmax, new: {args.paths}"
        )
    runs: dict[str, list[dict]] = {p: [] for p in paths}
    for r in range(args.rounds):
        for p in paths:
            runs[p].append(x := run_path(p, ckpt, args.episodes))
            print(f"round {r + 1} {p}: eval_s {x['eval_s']:.1f}", file=sys.stderr, flush=True)
    print(f"{args.episodes} games at once on seeds 1000-{999 + args.episodes}, {args.rounds} round(s)\n")
    print("| path | wall | `eval_s` | decisions (longest game) | ms per decision | vs old | mean score |")
    print("|---|---|---|---|---|---|---|")
    base = statistics.median(x["eval_s"] / x["decisions"] for x in runs["old"])
    for p in paths:
        rs = runs[p]
        ms = statistics.median(x["eval_s"] / x["decisions"] for x in rs)
        print(
            f"| {p} | {statistics.median(x['wall'] for x in rs):.1f} s "
            f"| {statistics.median(x['eval_s'] for x in rs):.1f} s "
            f"| {rs[0]['decisions']:,} ({rs[0]['longest']}) | {ms * 1000:.2f} | {ms / base:.2f}x "
            f"| {statistics.mean(rs[0]['scores']):.1f} |"
        )
    old = runs["old"][0]["scores"]
    print()
    for p in paths[1:]:
        same = sum(a == b for a, b in zip(old, runs[p][0]["scores"], strict=True))
        print(f"{p}: scores equal to old's game by game in {same} of {len(old)} games (first round)")


if __name__ == "__main__":
    main()
